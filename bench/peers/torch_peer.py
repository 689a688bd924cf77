"""PyTorch peer for bench/peers/run.py (run with /usr/bin/python3).

    torch_peer.py --engine eager|torchscript --case online|offline|clip --threads N

eager: the reference model (tools/reference/model.py) inside the window wrapper of
peer_export.py (clip: its ClipBatch, all 77 positions in one batch). torchscript: bench/peers/out/<case>.ts.pt (trace + freeze). Both run under
torch.no_grad with torch.set_num_threads(N) and one inter-op thread; the driver also
sets OMP_NUM_THREADS / OPENBLAS_NUM_THREADS = N in this process's environment before
start. Prints "ready ...", then serves stdin lines:
  run          -> one forward on the fixed input; prints elapsed ms (perf_counter)
  out PREFIX   -> one forward; writes PREFIX.<output>.f32 (raw little-endian float32)
  quit         -> exits
"""
import argparse
import ctypes
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parents[1] / "tools" / "reference"))


def blas_info():
    """Which BLAS torch loaded, and OpenBLAS's core type and pool size if it is OpenBLAS."""
    libs = sorted({ln.split()[-1] for ln in open("/proc/self/maps").read().splitlines()
                   if "blas" in ln.split()[-1]})
    for p in libs:
        try:
            lib = ctypes.CDLL(p)
            lib.openblas_get_corename.restype = ctypes.c_char_p
            lib.openblas_get_config.restype = ctypes.c_char_p
            version = lib.openblas_get_config().decode().split()[1]
            return (f"openblas={version} core={lib.openblas_get_corename().decode()} "
                    f"threads={lib.openblas_get_num_threads()}")
        except (OSError, AttributeError):
            continue
    return "blas=" + ",".join(Path(p).name for p in libs)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--engine", choices=["eager", "torchscript"], required=True)
    ap.add_argument("--case", required=True)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.set_num_interop_threads(1)
    import peer_export as E  # noqa: E402 - after the thread settings

    d = E.OUT / a.case
    meta = json.loads((d / "meta.json").read_text())
    sh = meta["shapes"]
    if "tokens" in sh:   # clip case: tokens [N,77] int64
        args = [torch.from_numpy(np.fromfile(d / "tokens.i64", "<i8").reshape(sh["tokens"]))]
    else:
        args = [torch.from_numpy(np.fromfile(d / "imu.f32", "<f4").reshape(sh["imu"]))]
    if "clip" in sh:
        args += [torch.from_numpy(np.fromfile(d / "clip.f32", "<f4").reshape(sh["clip"])),
                 torch.from_numpy(np.fromfile(d / "group.i64", "<i8").reshape(sh["group"])),
                 torch.from_numpy(np.fromfile(d / "time.f32", "<f4").reshape(sh["time"]))]
    if a.engine == "eager":
        import model as M  # noqa: E402
        model, _ = M.load_model(meta["weights"], need_clip=a.case == "clip")
        fn = E.make_wrapper(a.case, model, meta).eval()
    else:
        fn = torch.jit.load(str(E.OUT / f"{a.case}.ts.pt")).eval()
    names = meta["outputs"]
    print(f"ready torch {torch.__version__} {a.engine} intra={torch.get_num_threads()} "
          f"{blas_info()}", flush=True)
    with torch.no_grad():
        for line in sys.stdin:
            line = line.rstrip("\n")
            if line == "run":
                t0 = time.perf_counter()
                fn(*args)
                t1 = time.perf_counter()
                print(f"{(t1 - t0) * 1e3:.6f}", flush=True)
            elif line.startswith("out "):
                outs = fn(*args)
                for name, t in zip(names, outs):
                    t.float().contiguous().numpy().astype("<f4").tofile(f"{line[4:]}.{name}.f32")
                print("ok", flush=True)
            elif line == "quit":
                break
            else:
                print(f"error unknown command {line}", flush=True)


if __name__ == "__main__":
    try:
        main()
    except Exception as e:  # noqa: BLE001 - report over the protocol
        print(f"error {type(e).__name__}: {e}".replace("\n", " "), flush=True)
        sys.exit(1)
