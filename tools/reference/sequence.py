"""Reference driver for SPEC §8 offline sequences with SPEC §5 label selection.

Windows of T frames with hop T, the last one right-aligned to the end; a sequence
shorter than T is padded at the end with its last frame. Per window, labels are
selected as SPEC §5 says (select_labels below); overlapping frames take the later
window; the head output is smoothed (SPEC §7) over the stitched sequence, then split;
rotmat_smoothed comes from the smoothed 6D; one sim per window.

Labels: a JSON list of {"text", "group" (0 sequence, 1 frame), optional "start"/"end"}
with start/end in frames, or "start_s"/"end_s" in seconds (frames =
floor(s*60 + 0.5)); sequence labels may leave the span out ([0, n)). Two labels have
equal text when their texts are equal.

    python3 sequence.py --weights W.safetensors --input imu.safetensors --labels labels.json --out ref.safetensors
    python3 sequence.py --weights W.safetensors --golden-demo --frames 167 --seed 11 --out G.safetensors
    python3 sequence.py --weights W.safetensors --input imu.safetensors --labels labels.json \
        --bank B.safetensors --out ref.safetensors

--bank takes each label's CLIP features from a label bank (SPEC §5: `bank.features
[K,w]`, the K texts in `imutext.bank_labels`) by exact text instead of running the
CLIP tower, so a bank-only weights file (no text.clip.*, SPEC §9) runs; a text the
bank lacks goes through the tower when the file has one, else is an error. The output
then also holds `select.index [W,max_labels]` / `select.time` (the per-window SPEC §5
selection, -1 past the last).

--golden-demo makes the committed sequence golden: synth.generate(frames, seed) and a
fixed label set that merges equal frame labels, drops an empty span and selects
the ⌈k/3⌉ sequence labels in windows with k >= seq_label_threshold.
"""
import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import model as M  # noqa: E402
import safetensors_io  # noqa: E402
import synth  # noqa: E402


def span_frames(start_s, end_s):
    return math.floor(start_s * 60 + 0.5), math.floor(end_s * 60 + 0.5)


def normalise_labels(labels):
    """Spans in frames; labels whose span is empty after rounding dropped (warning)."""
    out = []
    for i, l in enumerate(labels):
        l = dict(l)
        if "start_s" in l:
            l["start"], l["end"] = span_frames(l.pop("start_s"), l.pop("end_s"))
        if l["group"] not in (0, 1):
            raise ValueError(f"label {i}: group {l['group']}, expected 0 or 1")
        if l["group"] == 1 and l.get("start") is None:
            raise ValueError(f"label {i}: a frame label needs a span")
        if l.get("start") is not None and l["start"] >= l["end"]:
            print(f"warning: label {i} ({l['text']!r}) has an empty span, dropped", file=sys.stderr)
            continue
        out.append(l)
    return out


def select_labels(cfg, labels, n, t0):
    """SPEC §5 for window [t0, t0+T): [(index, group, time)] in model order."""
    T, t1 = cfg["frames"], t0 + cfg["frames"]
    frame, seq = [], []
    for i, l in enumerate(labels):
        s, e = (l["start"], l["end"]) if l.get("start") is not None else (0, n)
        if max(s, t0) >= min(e, t1):
            continue
        (frame if l["group"] == 1 else seq).append([i, s, e])
    frame.sort(key=lambda c: (c[1], c[0]))
    kept = []
    for c in frame:   # equal text as the previous kept one: merge (hull)
        if kept and labels[kept[-1][0]]["text"] == labels[c[0]]["text"]:
            kept[-1][1] = min(kept[-1][1], c[1])
            kept[-1][2] = max(kept[-1][2], c[2])
        else:
            kept.append(c)
    if len(seq) >= cfg["seq_label_threshold"]:
        overlap = lambda c: min(c[2], t1) - max(c[1], t0)  # noqa: E731
        seq = sorted(seq, key=lambda c: (-overlap(c), c[0]))[:math.ceil(len(seq) / 3)]
    seq.sort(key=lambda c: (c[1], c[0]))
    out = []
    for i, s, e in kept + seq:
        lo, hi = max(s, t0), min(e, t1)
        out.append((i, labels[i]["group"], (lo + hi) / 2 - t0))
    return out[:cfg["max_labels"]]


def window_starts(L, T):
    if L <= T:
        return [0]
    starts = list(range(0, L - T + 1, T))
    if L % T:
        starts.append(L - T)
    return starts


def read_bank(path):
    """A label bank: ({text: row}, features [K,w])."""
    tensors, meta = safetensors_io.load(path)
    if meta.get("imutext.format") != "1":
        raise ValueError(f"{path}: imutext.format is {meta.get('imutext.format')!r}, want '1'")
    texts = json.loads(meta["imutext.bank_labels"])
    feats = tensors["bank.features"].float()
    if feats.shape[0] != len(texts):
        raise ValueError(f"{path}: bank.features has {feats.shape[0]} rows for {len(texts)} labels")
    return {t: i for i, t in enumerate(texts)}, feats


def label_features(model, labels, tokens, bank=None, bank_path="bank"):
    """CLIP features [N,w] of the labels: bank rows by exact text (SPEC §5), the rest
    through the model's CLIP tower; a text the bank lacks is an error without one."""
    w = model.cfg["text"]["width"]
    if not labels:
        return torch.zeros(0, w)
    index, feats = bank if bank is not None else ({}, None)
    miss = [i for i, l in enumerate(labels) if l["text"] not in index]
    if miss and not getattr(model, "has_clip", True):
        raise ValueError(f"label {labels[miss[0]]['text']!r} is not in {bank_path} and the weights have no "
                         "text.clip.* to encode it")
    out = torch.zeros(len(labels), w)
    with torch.no_grad():
        if miss:
            out[miss] = model.text.clip(tokens[miss]).float()
    for i, l in enumerate(labels):
        if l["text"] in index:
            out[i] = feats[index[l["text"]]]
    return out


def run_sequence(model, imu_raw, labels, tokens, clip=None):
    """imu_raw [L,6,12]; labels (normalised, see normalise_labels); tokens [N,ctx] I32;
    clip: the labels' CLIP features [N,w] (label_features), else CLIP on the tokens.
    Returns ({name: tensor}, selections)."""
    cfg = model.cfg
    if not model.offline:
        raise ValueError("the offline driver needs an offline model (text + fusion)")
    L, T = imu_raw.shape[0], cfg["frames"]
    if L < 1:
        raise ValueError("need at least one frame")
    imu = M.normalize_imu(imu_raw, cfg["acc_scale"])
    if clip is None:
        clip = label_features(model, labels, tokens)
    C = 9 * len(cfg["joints"]) + 3
    y = torch.empty(L, C)
    sigma = torch.empty(L, 72)
    sims, selections = [], []
    for t0 in window_starts(L, T):
        frames = [min(t0 + i, L - 1) for i in range(T)]
        sel = select_labels(cfg, labels, L, t0)
        selections.append(sel)
        idx = torch.tensor([s[0] for s in sel], dtype=torch.long)
        group = torch.tensor([s[1] for s in sel], dtype=torch.int32)
        time_ = torch.tensor([s[2] for s in sel], dtype=torch.float32)
        with torch.no_grad():
            out, trace = model(imu[frames], tokens[idx], group, time_, clip_features=clip[idx])
        k = min(T, L - t0)
        y[t0:t0 + k] = trace["head.out"][:k]        # later windows overwrite
        sigma[t0:t0 + k] = out["sigma"][:k]
        sims.append(out["sim"])
    J = len(cfg["joints"])
    ys = M.smooth(y, cfg["smooth_window"])
    res = {"sigma": sigma.reshape(L, 72), "head.out": y, "head.out_smoothed": ys, "sim": torch.stack(sims)}
    res.update(M.split_outputs(y, J))
    res.update({k + "_smoothed": v for k, v in M.split_outputs(ys, J).items()})
    return res, selections


def text_tokens(cfg, text):
    """Token ids for a label text: CLIP BPE for the CLIP vocabulary, else ids derived
    from SHA-256 of the text (equal texts give equal ids)."""
    t = cfg["text"]
    ctx = t["context"]
    if t["vocab"] == 49408:
        import tokenizer
        return torch.tensor(tokenizer.Tokenizer().tokens(text, ctx), dtype=torch.int32)
    h = hashlib.sha256(text.encode()).digest()
    k = 1 + h[0] % 8
    ids = [t["sot"]] + [1 + b % (t["vocab"] - 3) for b in h[1:1 + k]] + [t["eot"]]
    return torch.tensor(ids + [0] * (ctx - len(ids)), dtype=torch.int32)


def demo_labels(L):
    """Frame labels (merging, an empty span, a span past the end, one outside) and 17
    sequence labels (12 without span), so windows have k >= 15 sequence labels."""
    f = [("walk", 0, 40), ("walk", 35, 70), ("wave", 50, 100), ("walk", 100, 130),
         ("jump", 120, L), ("wave", 125, 150), ("noop", 90, 90), ("sit", L - 7, L + 40),
         ("kick", L + 5, L + 20)]
    labels = [{"text": t, "group": 1, "start": s, "end": e} for t, s, e in f]
    # "fast" comes first in file order: chosen where its overlap ties the largest (and
    # then sorted after the moods by start), not where it is small; "outdoor" is early
    # too but never among the largest.
    spanned = [("fast", 60, L), ("outdoor", 0, 30), ("tired", 20, 120), ("brief", 90, 100),
               ("whole", 0, L)]
    for i in range(12):
        if i % 3 == 0 and spanned:
            t, s, e = spanned.pop(0)
            labels.append({"text": t, "group": 0, "start": s, "end": e})
        labels.append({"text": f"mood {i}", "group": 0})
    for t, s, e in spanned:
        labels.append({"text": t, "group": 0, "start": s, "end": e})
    return labels


def selection_tensors(cfg, selections):
    """select.index [W,max_labels] (-1 past the last) and select.time: SPEC §5 per window."""
    W, K = len(selections), cfg["max_labels"]
    sel_index = torch.full((W, K), -1, dtype=torch.int32)
    sel_time = torch.zeros(W, K)
    for w, sel in enumerate(selections):
        for k, (i, _, t) in enumerate(sel):
            sel_index[w, k], sel_time[w, k] = i, t
    return {"select.index": sel_index, "select.time": sel_time}


def golden_tensors(cfg, imu_raw, labels, res, selections):
    """The committed golden: inputs, per-window selections and the outputs the C++
    driver must match (head.out holds rot6d/pos/root_vel; sigma and the rotmat
    tensors are left out for size: rotmat* is the Gram-Schmidt of the 6D in head.out*,
    SPEC §7, which every window golden checks)."""
    N = len(labels)
    tokens = torch.stack([text_tokens(cfg, l["text"]) for l in labels]) if N else \
        torch.zeros(0, cfg["text"]["context"], dtype=torch.int32)
    span = torch.tensor([[l["start"], l["end"]] if l.get("start") is not None else [-1, -1]
                         for l in labels], dtype=torch.int32).reshape(N, 2)
    return {"imu_raw": imu_raw, "label_tokens": tokens, "label_group":
            torch.tensor([l["group"] for l in labels], dtype=torch.int32), "label_span": span,
            **selection_tensors(cfg, selections),
            **{k: res[k] for k in ("head.out", "head.out_smoothed", "sim")}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", required=True)
    ap.add_argument("--input", help="safetensors with imu_raw [L,6,12]")
    ap.add_argument("--labels", help="labels JSON")
    ap.add_argument("--golden-demo", action="store_true")
    ap.add_argument("--frames", type=int, default=167)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--out", required=True)
    ap.add_argument("--bank", help="label bank: CLIP features by text (a bank-only file needs one)")
    a = ap.parse_args(argv)
    model, meta = M.load_model(a.weights, need_clip=a.bank is None)
    cfg = model.cfg
    if a.golden_demo:
        imu_raw = synth.generate(a.frames, a.seed)
        raw_labels = demo_labels(a.frames)
    else:
        tensors, _ = safetensors_io.load(a.input)
        imu_raw = tensors["imu_raw"].float()
        raw_labels = json.loads(Path(a.labels).read_text()) if a.labels else []
    labels = normalise_labels(raw_labels)
    tokens = torch.stack([text_tokens(cfg, l["text"]) for l in labels]) if labels else \
        torch.zeros(0, cfg["text"]["context"], dtype=torch.int32)
    bank = read_bank(a.bank) if a.bank else None
    res, selections = run_sequence(model, imu_raw, labels, tokens,
                                   label_features(model, labels, tokens, bank, a.bank))
    info = {"weights": Path(a.weights).name, "frames": imu_raw.shape[0], "source": "tools/reference/sequence.py",
            "labels": labels, "windows": window_starts(imu_raw.shape[0], cfg["frames"])}
    gmeta = {"imutext.format": "1", "imutext.config": meta["imutext.config"], "imutext.sequence": json.dumps(info)}
    if a.golden_demo:
        safetensors_io.save(a.out, golden_tensors(cfg, imu_raw, labels, res, selections), gmeta)
    else:
        safetensors_io.save(a.out, {**res, **(selection_tensors(cfg, selections) if a.bank else {})}, gmeta)
    for w, sel in zip(info["windows"], selections):
        print(f"window t0={w}: " + ", ".join(f"{labels[i]['text']}@{t:g}" for i, _, t in sel))
    print(f"{a.out}: {imu_raw.shape[0]} frames, {len(selections)} windows, sim {res['sim'].tolist()}")


if __name__ == "__main__":
    main()
