"""Export the base models for the peer benchmark (run with /usr/bin/python3).

For each case it writes, under bench/peers/out/:
  <case>.ts.pt       TorchScript: torch.jit.trace + torch.jit.freeze of the window wrapper
  <case>.onnx        ONNX opset 17 of the same wrapper (if it exports)
  <case>/            the fixed input window as raw little-endian files (imu.f32 [80,6,12];
                     offline also clip.f32 [N,w], group.i64 / group.i32 [N], time.f32 [N])
                     and meta.json (shapes, weights path, export status); clip: tokens.i64 /
                     tokens.i32 [8,77] (the golden's label_tokens)
The wrapper runs one normalised window to the SPEC §7 outputs the C++ Session gives:
head output y [T,138], rotmat [T,15,3,3], sigma [T,72] and (offline) sim. No
smoothing (the Session does not smooth either), and online models skip the sensor CLS
(SPEC §4 lets online engines skip it; the Session does). The clip case is the frozen
CLIP text tower alone (ClipBatch below): tokens [8,77] -> features [8,512].

Inputs are the golden files' windows; the offline labels are the golden's 8 label texts
looked up in the label bank (weights/base_offline.bank.safetensors), i.e. bank CLIP
features, as imutext runs them. The wrapper is checked against the golden (eager) and
TorchScript against eager before anything is written.

    /usr/bin/python3 bench/peers/peer_export.py [--force] [--cases online,offline]
"""
import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools" / "reference"))
import model as M  # noqa: E402
import safetensors_io  # noqa: E402

OUT = Path(__file__).resolve().parent / "out"
WEIGHTS = ROOT / "weights"

# case -> (weights, golden, bank or None). "clip" is the frozen CLIP text tower alone on
# the golden's 8 labels x 77 tokens (label_tokens -> text.clip.out).
CASES = {
    "online": ("base_online.safetensors", "base_online.golden.safetensors", None),
    "offline": ("base_offline.safetensors", "base_offline.golden.safetensors",
                "base_offline.bank.safetensors"),
    "clip": ("base_offline.safetensors", "base_offline.golden.safetensors", None),
}


def rel_err(a, b):
    a, b = a.detach().double(), b.detach().double()
    return float((a - b).abs().max() / max(float(b.abs().max()), 1e-30))


class OnlineWindow(nn.Module):
    """imu [T,6,12] -> (y [T,138], rotmat [T,15,3,3], sigma [T,72])."""

    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, imu):
        trace = {}
        sigma, o = self.m.sensor(imu, trace)
        x = o
        T, C = x.shape
        htt = self.m.htt
        for s, stage in enumerate(htt.stages):   # HTT.forward without the sensor CLS
            window, shift = M.stage_window(x.shape[0], htt.window)
            for b, blk in enumerate(stage.blocks):
                x = blk(x, window=window, shift=shift if b % 2 else 0)
            if stage.merge is not None:
                x = stage.merge(x)
        f = htt.restore(htt.norm(x)).reshape(T, C)
        y = self.m.head(f)
        J = len(self.m.cfg["joints"])
        return y, M.split_outputs(y, J)["rotmat"], sigma


class OfflineWindow(nn.Module):
    """imu [T,6,12], clip [N,w] (bank features), group [N] int64, time [N] float ->
    (y [T,138], rotmat [T,15,3,3], sigma [T,72], sim [])."""

    def __init__(self, m, n_labels):
        super().__init__()
        self.m = m
        self.n = n_labels

    def forward(self, imu, clip, group, time):
        trace = {}
        m = self.m
        sigma, o = m.sensor(imu, trace)
        f, f_cls = m.htt(o, trace)
        valid = torch.ones(self.n, dtype=torch.bool)
        t = m.text(None, group, time, valid, trace, clip_features=clip)
        x = m.fusion(f, t, time, valid, trace)
        sim = torch.nn.functional.cosine_similarity(f_cls, t[0], dim=0, eps=1e-8)
        y = m.head(x)
        J = len(m.cfg["joints"])
        return y, M.split_outputs(y, J)["rotmat"], sigma, sim


class ClipBatch(nn.Module):
    """tokens [N,context] int64 -> features [N,w]: the reference's frozen CLIP blocks
    (model.text.clip, same modules and weights) run the way CLIP itself runs them: one
    [context, N, w] batch over all 77 positions under the causal mask, then the feature
    at each row's first EOT (no ln_final). The reference CLIPText.forward loops over the
    labels in Python on each one's own prefix (a per-label list that tracing would bake
    in); the causal mask makes both give the same EOT features (checked against the
    golden's text.clip.out)."""

    def __init__(self, clip):
        super().__init__()
        self.c = clip

    def forward(self, tokens):
        c = self.c
        L = tokens.shape[1]
        mask = torch.full((L, L), float("-inf"), dtype=c.positional_embedding.dtype).triu(1)
        x = (c.token_embedding(tokens) + c.positional_embedding[:L]).permute(1, 0, 2)
        for blk in c.transformer.resblocks:
            x = blk(x, mask)
        first_eot = (tokens == c.eot).int().argmax(-1)
        return (x.permute(1, 0, 2)[torch.arange(tokens.shape[0]), first_eot],)


OUTPUT_NAMES = {"online": ["head_out", "rotmat", "sigma"],
                "offline": ["head_out", "rotmat", "sigma", "sim"],
                "clip": ["features"]}


INPUT_NAMES = {"online": ["imu"], "offline": ["imu", "clip", "group", "time"],
               "clip": ["tokens"]}


def make_wrapper(case, model, meta):
    if case == "online":
        return OnlineWindow(model)
    if case == "offline":
        return OfflineWindow(model, meta["n_labels"])
    return ClipBatch(model.text.clip)


def case_inputs(case):
    wname, gname, bname = CASES[case]
    g, gmeta = safetensors_io.load(str(WEIGHTS / gname))
    inputs = {"imu": g["imu"].float().contiguous()}
    meta = {"case": case, "weights": str(WEIGHTS / wname), "golden": str(WEIGHTS / gname)}
    if case == "clip":
        inputs = {"tokens": g["label_tokens"].long().contiguous()}
        meta["n_labels"] = int(inputs["tokens"].shape[0])
        return inputs, g, meta
    if bname is not None:
        labels = json.loads(gmeta["imutext.golden"])["labels"]
        bank, bmeta = safetensors_io.load(str(WEIGHTS / bname))
        bank_labels = json.loads(bmeta["imutext.bank_labels"])
        rows = [bank_labels.index(text) for text in labels]   # ValueError if a text is missing
        inputs["clip"] = bank["bank.features"][rows].float().contiguous()
        inputs["group"] = g["label_group"].long().contiguous()
        inputs["time"] = g["label_time"].float().contiguous()
        meta.update(bank=str(WEIGHTS / bname), labels=labels, n_labels=len(labels))
        # bank rows must be the golden's CLIP output for the same texts
        err = rel_err(inputs["clip"], g["text.clip.out"])
        if err > 1e-6:
            raise SystemExit(f"{case}: bank features differ from golden text.clip.out ({err:.2e})")
    return inputs, g, meta


def golden_outputs(case, g):
    if case == "clip":
        return [g["text.clip.out"]]
    out = [g["head.out"], g["rotmat"], g["sigma"]]
    if case == "offline":
        out.append(g["sim"])
    return out


def write_inputs(case, inputs, meta):
    d = OUT / case
    d.mkdir(parents=True, exist_ok=True)
    meta["shapes"] = {k: list(v.shape) for k, v in inputs.items()}
    meta["outputs"] = OUTPUT_NAMES[case]
    if case == "clip":
        inputs["tokens"].numpy().astype("<i8").tofile(d / "tokens.i64")
        inputs["tokens"].numpy().astype("<i4").tofile(d / "tokens.i32")
        (d / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
        return
    inputs["imu"].numpy().astype("<f4").tofile(d / "imu.f32")
    meta["shapes"] = {k: list(v.shape) for k, v in inputs.items()}
    if "clip" in inputs:
        inputs["clip"].numpy().astype("<f4").tofile(d / "clip.f32")
        inputs["group"].numpy().astype("<i8").tofile(d / "group.i64")
        inputs["group"].numpy().astype("<i4").tofile(d / "group.i32")
        inputs["time"].numpy().astype("<f4").tofile(d / "time.f32")
    meta["outputs"] = OUTPUT_NAMES[case]
    (d / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")


def export_case(case, force):
    ts_path, onnx_path = OUT / f"{case}.ts.pt", OUT / f"{case}.onnx"
    meta_path = OUT / case / "meta.json"
    sources = [WEIGHTS / f for f in CASES[case] if f] + [Path(__file__), Path(M.__file__)]
    if not force and ts_path.exists() and meta_path.exists() and \
            "onnx" in json.loads(meta_path.read_text()) and \
            all(f.stat().st_mtime < ts_path.stat().st_mtime for f in sources):
        print(f"[export] {case}: up to date ({OUT.relative_to(ROOT)})")
        return
    t0 = time.time()
    inputs, g, meta = case_inputs(case)
    model, _ = M.load_model(meta["weights"], need_clip=case == "clip")
    wrapper = make_wrapper(case, model, meta).eval()
    names = INPUT_NAMES[case]
    args = tuple(inputs[n] for n in names)
    with torch.no_grad():
        ref = wrapper(*args)
    # The wrapper must reproduce the golden (same reference code, same inputs).
    for name, a, b in zip(OUTPUT_NAMES[case], ref, golden_outputs(case, g)):
        err = rel_err(a, b)
        print(f"[export] {case}: eager wrapper vs golden {name}: rel err {err:.2e}")
        if err > 1e-6:
            raise SystemExit(f"{case}: wrapper disagrees with the golden on {name}")

    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")   # trace warnings about Python ints / bool()
        traced = torch.jit.trace(wrapper, args, check_trace=True)
        frozen = torch.jit.freeze(traced.eval())
        for _ in range(3):                # let the profiling executor specialise
            got = frozen(*args)
    for name, a, b in zip(OUTPUT_NAMES[case], got, ref):
        err = rel_err(a, b)
        print(f"[export] {case}: TorchScript vs eager {name}: rel err {err:.2e}")
        if err > 1e-5:
            raise SystemExit(f"{case}: TorchScript disagrees with eager on {name}")
    OUT.mkdir(parents=True, exist_ok=True)
    torch.jit.save(frozen, str(ts_path))

    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(wrapper, args, str(onnx_path), opset_version=17,
                              input_names=names, output_names=OUTPUT_NAMES[case],
                              do_constant_folding=True)
        meta["onnx"] = {"ok": True, "path": str(onnx_path), "opset": 17}
        print(f"[export] {case}: ONNX opset 17 -> {onnx_path.relative_to(ROOT)}")
    except Exception as e:  # noqa: BLE001 - record why, the driver skips the engine
        meta["onnx"] = {"ok": False, "error": f"{type(e).__name__}: {e}"[:2000]}
        if onnx_path.exists():
            onnx_path.unlink()
        print(f"[export] {case}: ONNX export FAILED: {meta['onnx']['error'][:300]}")
    # eager reference outputs of the wrapper, for the record (the driver compares
    # every engine against the eager child's own outputs)
    d = OUT / case
    d.mkdir(parents=True, exist_ok=True)
    for name, a in zip(OUTPUT_NAMES[case], ref):
        a.detach().float().contiguous().numpy().astype("<f4").tofile(d / f"ref.{name}.f32")
    meta["torch"] = torch.__version__
    write_inputs(case, inputs, meta)
    print(f"[export] {case}: done in {time.time() - t0:.1f} s")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--force", action="store_true", help="re-export even if the files exist")
    ap.add_argument("--cases", default=",".join(CASES))
    a = ap.parse_args()
    torch.set_num_threads(2)
    for case in a.cases.split(","):
        export_case(case, a.force)


if __name__ == "__main__":
    main()
