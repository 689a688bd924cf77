"""Peak resident memory of `imutext run --mode stream` against the input's length.

    tools/reference/python.sh bench/stream_memory.py [--cli build/imutext]
        [--weights weights/tiny_online_default.safetensors] [--frames 10000,100000,1000000]

Makes inputs of N frames by tiling the shipped sample (weights/sample_imu.safetensors,
317 raw frames) as a safetensors file and as a CSV recording (quaternion layout), runs
the CLI on each under GNU time (/usr/bin/time, Debian's `time`) and reads its peak RSS. Streaming reads and writes the files incrementally, so the figure should
not grow with N; the output file (about 2 KB a frame) is written and deleted.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools" / "reference"))
import safetensors_io  # noqa: E402
import torch  # noqa: E402


def rotmat_to_quat(R):
    """Unit quaternions (w, x, y, z) of rotation matrices [..., 3, 3] (Shepperd's method)."""
    R = np.asarray(R, np.float64)
    q = np.empty(R.shape[:-2] + (4,))
    tr = np.trace(R, axis1=-2, axis2=-1)
    w = np.sqrt(np.maximum(0, 1 + tr)) / 2
    x = np.sqrt(np.maximum(0, 1 + R[..., 0, 0] - R[..., 1, 1] - R[..., 2, 2])) / 2
    y = np.sqrt(np.maximum(0, 1 - R[..., 0, 0] + R[..., 1, 1] - R[..., 2, 2])) / 2
    z = np.sqrt(np.maximum(0, 1 - R[..., 0, 0] - R[..., 1, 1] + R[..., 2, 2])) / 2
    x = np.copysign(x, R[..., 2, 1] - R[..., 1, 2])
    y = np.copysign(y, R[..., 0, 2] - R[..., 2, 0])
    z = np.copysign(z, R[..., 1, 0] - R[..., 0, 1])
    q[..., 0], q[..., 1], q[..., 2], q[..., 3] = w, x, y, z
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def write_inputs(d, n):
    raw = safetensors_io.load(str(ROOT / "weights" / "sample_imu.safetensors"))[0]["imu_raw"].numpy()
    reps = -(-n // raw.shape[0])
    x = np.tile(raw, (reps, 1, 1))[:n].astype(np.float32)
    st = Path(d) / f"in_{n}.safetensors"
    safetensors_io.save(str(st), {"imu_raw": torch.from_numpy(x)}, {})
    q = rotmat_to_quat(x[:, :, 3:].reshape(n, 6, 3, 3))
    csv = Path(d) / f"in_{n}.csv"
    with open(csv, "w") as f:
        f.write("frame,sensor,qw,qx,qy,qz,ax,ay,az\n")
        frame = np.repeat(np.arange(n), 6)
        sensor = np.tile(np.arange(6), n)
        cols = np.column_stack([q.reshape(-1, 4), x[:, :, :3].reshape(-1, 3)])
        for lo in range(0, n * 6, 600000):
            hi = min(lo + 600000, n * 6)
            body = "\n".join(f"{fr},{s}," + ",".join(f"{v:.7g}" for v in c)
                             for fr, s, c in zip(frame[lo:hi], sensor[lo:hi], cols[lo:hi]))
            f.write(body + "\n")
    return st, csv


def peak_rss_mb(cmd):
    # GNU time's own child: this process (torch loaded) is not forked into the figure,
    # as it would be through fork/exec here (Linux keeps the pre-exec peak in ru_maxrss).
    t0 = time.time()
    r = subprocess.run(["/usr/bin/time", "-f", "%M"] + cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{r.stdout}{r.stderr}")
    return int(r.stderr.strip().splitlines()[-1]) / 1024, time.time() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cli", default=str(ROOT / "build" / "imutext"))
    ap.add_argument("--weights", default=str(ROOT / "weights" / "tiny_online_default.safetensors"))
    ap.add_argument("--frames", default="10000,100000,1000000")
    ap.add_argument("--threads", default="2")
    a = ap.parse_args()
    print(f"| frames | input | peak RSS (MB) | wall (s) |\n|---:|---|---:|---:|")
    with tempfile.TemporaryDirectory(dir=os.environ.get("TMPDIR", "/var/tmp")) as d:
        for n in [int(v) for v in a.frames.split(",")]:
            st, csv = write_inputs(d, n)
            for label, path in (("safetensors", st), ("csv", csv)):
                out = Path(d) / "out.safetensors"
                rss, wall = peak_rss_mb([a.cli, "run", "--mode", "stream", "--threads", a.threads, "--weights",
                                         a.weights, "--input", str(path), "--output", str(out)])
                print(f"| {n} | {label} | {rss:.1f} | {wall:.1f} |", flush=True)
                out.unlink()
            st.unlink()
            csv.unlink()


if __name__ == "__main__":
    main()
