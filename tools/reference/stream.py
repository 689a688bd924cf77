"""Reference driver for SPEC §8 online streaming: any length L >= 1 in, one output
per real frame out, each taken from the window run that emits it.

With n frames received, whenever n is a multiple of stream_hop (h), the graph runs
on frames [n-T, n) (indices below 0 repeat frame 0) and emits window positions
stream_emit ... stream_emit+h-1, i.e. frames n-T+stream_emit+k. At the end of the
stream copies of the last frame are appended (indices past L-1 repeat frame L-1)
until every real frame has been emitted once; frames < 0 or >= L are never emitted.

    python3 stream.py --weights W.safetensors --input imu.safetensors --out ref.safetensors
"""
import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import model as M  # noqa: E402
import safetensors_io  # noqa: E402

# rotmat is left out for size: it is rot6d's Gram-Schmidt (SPEC §7), which every
# window golden checks; consumers derive it from rot6d.
OUTPUTS = ("rot6d", "pos", "root_vel", "sigma")


def schedule(L, T, hop, emit):
    """Yield (n, frames, emitted) per run: frames = the T source frame indices of
    the window (clamped into [0, L)), emitted = [(window position, frame)]."""
    n = hop
    while n - T + emit <= L - 1:          # the run's first emitted frame is still real
        first = n - T + emit
        emitted = [(emit + k, first + k) for k in range(hop) if 0 <= first + k < L]
        frames = [min(max(i, 0), L - 1) for i in range(n - T, n)]
        yield n, frames, emitted
        n += hop


def stream(model, imu_raw):
    """Per-frame outputs {name: [L, ...]} of the online model over imu_raw [L,6,12]."""
    cfg = model.cfg
    if model.offline:
        raise ValueError("streaming is for online models (SPEC §8); this file has text/fusion")
    L = imu_raw.shape[0]
    if L < 1:
        raise ValueError("need at least one frame")
    # §1 normalisation is per frame, so normalising the whole sequence first is the
    # same as normalising each window's frames.
    imu = M.normalize_imu(imu_raw, cfg["acc_scale"])
    result, seen = {}, torch.zeros(L, dtype=torch.long)
    for n, frames, emitted in schedule(L, cfg["frames"], cfg["stream_hop"], cfg["stream_emit"]):
        if not emitted:
            continue
        with torch.no_grad():
            out, _ = model(imu[frames])
        for name in OUTPUTS:
            if name not in result:
                result[name] = torch.empty(L, *out[name].shape[1:], dtype=out[name].dtype)
            for pos, f in emitted:
                result[name][f] = out[name][pos]
        for _, f in emitted:
            seen[f] += 1
    assert bool((seen == 1).all()), "every real frame must be emitted exactly once"
    return result


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", required=True)
    ap.add_argument("--input", required=True, help="safetensors with imu_raw [L,6,12]")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    model, meta = M.load_model(a.weights, need_clip=False)
    tensors, _ = safetensors_io.load(a.input)
    imu_raw = tensors["imu_raw"].float()
    out = stream(model, imu_raw)
    info = {"weights": Path(a.weights).name, "input": Path(a.input).name,
            "frames": imu_raw.shape[0], "source": "tools/reference/stream.py"}
    safetensors_io.save(a.out, out, {"imutext.format": "1", "imutext.config": meta["imutext.config"],
                                     "imutext.stream": json.dumps(info)})
    print(f"{a.out}: {imu_raw.shape[0]} frames, " + ", ".join(f"{k} {list(v.shape)}" for k, v in out.items()))


if __name__ == "__main__":
    main()
