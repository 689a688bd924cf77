#!/usr/bin/env python3
"""Seed corpora for the libFuzzer targets, generated from the committed files (nothing
big is committed): tools/fuzz.sh runs `make_seeds.py <corpus dir>` before fuzzing.

  safetensors/  every committed weights/golden/reference file under 512 KB, plus small
                hand-made files (each dtype, empty tensors, 0-d, metadata only)
  config/       the imutext.config JSON of every committed model, and variants
  bank/         label banks for the tiny offline model (with and without a digest)
  session/      windows: mode byte + the goldens' imu as raw floats, and scaled bytes
  tokenizer/    the lines of weights/sample_labels.txt and a few awkward texts
  labels/       labels files: the list form (frames, seconds, tokens) and BABEL's form
  recording/    CSV recordings: quaternion and matrix layouts, a BOM with CRLF lines
"""
import json
import os
import random
import struct
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
W = os.path.join(ROOT, "weights")


def read_st(path):
    b = open(path, "rb").read()
    n = struct.unpack("<Q", b[:8])[0]
    return b, json.loads(b[8:8 + n]), 8 + n


def tensor(path, name):
    b, h, d0 = read_st(path)
    e = h[name]
    return b[d0 + e["data_offsets"][0]:d0 + e["data_offsets"][1]]


def make_st(tensors, metadata=None):
    """tensors: list of (name, dtype, shape, raw bytes)."""
    h, off, data = {}, 0, b""
    if metadata is not None:
        h["__metadata__"] = metadata
    for name, dt, shape, raw in tensors:
        h[name] = {"dtype": dt, "shape": shape, "data_offsets": [off, off + len(raw)]}
        off += len(raw)
        data += raw
    t = json.dumps(h).encode()
    t += b" " * ((8 - len(t) % 8) % 8)
    return struct.pack("<Q", len(t)) + t + data


def put(d, name, data):
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def main(out):
    committed = sorted(f for f in os.listdir(W) if f.endswith(".safetensors") and not f.startswith("base_")
                       and not f.startswith("sample_imu.ref.base"))
    # safetensors
    d = os.path.join(out, "safetensors")
    for f in committed:
        p = os.path.join(W, f)
        if os.path.getsize(p) <= 512 * 1024:
            put(d, f, open(p, "rb").read())
    f32 = struct.pack("<4f", 1.0, -2.0, float("inf"), float("nan"))
    put(d, "dtypes.safetensors", make_st([
        ("a", "F32", [2, 2], f32), ("b", "F16", [3], struct.pack("<3H", 0x3c00, 0x0001, 0x7c00)),
        ("c", "BF16", [2], struct.pack("<2H", 0x3f80, 0xff80)), ("d", "I64", [2], struct.pack("<2q", 1, -(1 << 40))),
        ("e", "I32", [1], struct.pack("<i", 7)), ("f", "U8", [3], b"xyz"), ("g", "F64", [1], struct.pack("<d", 0.5)),
        ("h", "F32", [0, 5], b""), ("i", "F32", [], struct.pack("<f", 3.0))], {"k": "v"}))
    put(d, "metadata_only.safetensors", make_st([], {"imutext.format": "1", "imutext.config": "{}"}))
    put(d, "empty_header.safetensors", struct.pack("<Q", 2) + b"{}")
    # config
    d = os.path.join(out, "config")
    for f in committed:
        _, h, _ = read_st(os.path.join(W, f))
        cfg = h.get("__metadata__", {}).get("imutext.config")
        if cfg:
            put(d, f.replace(".safetensors", ".json"), cfg)
            j = json.loads(cfg)
            j["frames"], j["stream_emit"] = 4096, 0
            put(d, f.replace(".safetensors", ".frames.json"), json.dumps(j))
    # bank: for the tiny offline model (text width from its config)
    d = os.path.join(out, "bank")
    cfg = json.loads(read_st(os.path.join(W, "tiny_offline_stress.safetensors"))[1]["__metadata__"]["imutext.config"])
    w = cfg["text"]["width"]
    rnd = random.Random(1)
    labels = ["walk", "run", "sit down", "wave with the right hand", "é ü 漢字"]
    for k in (0, 1, len(labels)):
        feats = struct.pack("<%df" % (k * w), *[rnd.gauss(0, 1) for _ in range(k * w)])
        meta = {"imutext.format": "1", "imutext.bank_labels": json.dumps(labels[:k])}
        put(d, "bank%d.safetensors" % k, make_st([("bank.features", "F32", [k, w], feats)], meta))
    meta["imutext.clip_digest"] = "0" * 64
    put(d, "bank_digest.safetensors", make_st([("bank.features", "F32", [len(labels), w], feats)], meta))
    # session: mode byte (< 128: raw floats; >= 128: scaled bytes) + payload
    d = os.path.join(out, "session")
    for f in ("tiny_online_stress.golden.safetensors", "tiny_online_default.golden.safetensors"):
        imu = tensor(os.path.join(W, f), "imu")
        put(d, f + ".raw", bytes([0]) + imu)
        put(d, f + ".raw1", bytes([1]) + imu[:72 * 4 * 5])
    for m in range(128, 136):
        put(d, "scaled%d" % m, bytes([m]) + bytes(rnd.randrange(256) for _ in range(72 * 3)))
    # tokenizer
    d = os.path.join(out, "tokenizer")
    texts = [l.split("\t")[-1].strip() for l in open(os.path.join(W, "sample_labels.txt"), encoding="utf-8")]
    texts += ["", "<|startoftext|>a<|endoftext|>", "&amp;lt;b&gt; it's  don't", "İSTANBUL ΣΑΣ", "x" * 300,
              "🙂👍🏽", "a\u00a0b\u2028c", "12345 3.14 ½"]
    for i, t in enumerate(texts):  # byte 0 is the mode (tokenizer_one in targets.h)
        for mode in range(4):
            put(d, "text%d.%d" % (i, mode), bytes([mode]) + t.encode())
    gz = os.path.join(ROOT, "..", "shared", "data", "clip", "bpe_simple_vocab_16e6.txt.gz")
    if os.path.exists(gz):
        import gzip
        head = gzip.open(gz, "rt", encoding="utf-8").read().split("\n")[:300]
        put(d, "merges", bytes([4]) + "\n".join(head).encode())
    # labels (parse_labels_json): the forms README documents for --labels
    d = os.path.join(out, "labels")
    put(d, "list.json", json.dumps([
        {"text": "walk", "group": "frame", "start": 0, "end": 90},
        {"text": "sit down", "group": "frame", "start_s": 1.5, "end_s": 3.0},
        {"text": "dance", "group": "sequence"},
        {"text": "wave", "group": 1, "start": 10, "end": 20, "tokens": [49406, 320, 49407]}]))
    put(d, "babel.json", json.dumps({
        "seq_ann": {"labels": [{"raw_label": "walk and turn", "proc_label": "walk"}]},
        "frame_ann": {"labels": [{"raw_label": "turn left", "start_t": 0.5, "end_t": 1.25},
                                 {"proc_label": "stand", "start_t": 2, "end_t": 2.001}]}}))
    put(d, "empty.json", "[]")
    put(d, "tokens_only.json", json.dumps([{"group": 0, "tokens": [49406, 320, 49407]}]))
    # recording (parse_recording_csv): README's CSV in both layouts, a BOM and CRLF
    d = os.path.join(out, "recording")
    rows = "".join(f"{f},{s},0.7071,0,0,0.7071,0.1,-0.2,9.8\n" for f in range(2) for s in range(6))
    put(d, "quat.csv", "frame,sensor,qw,qx,qy,qz,ax,ay,az\n" + rows)
    names = ["pelvis", "left_lower_leg", "right_lower_leg", "left_wrist", "right_wrist", "head"]
    mat = "".join(f"0,{n},0,-1,0,1,0,0,0,0,1,1,2,3\n" for n in names)
    put(d, "matrix.csv", "frame,sensor,r00,r01,r02,r10,r11,r12,r20,r21,r22,ax,ay,az\n" + mat)
    put(d, "bom_crlf.csv", ("\ufeffFRAME,SENSOR,QW,QX,QY,QZ,AX,AY,AZ\n" + rows).replace("\n", "\r\n"))
    print("seeds in", out)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "build-fuzz/corpus")
