"""Synthetic raw IMU sequences: smooth, plausible motion at 60 Hz, seeded.

The body is a root (pelvis) frame that walks along a slowly turning heading with
some sway and bob; five more sensors hang off it at fixed body offsets that wiggle
a little, and every sensor's orientation is the body orientation times a fixed
mounting rotation times a slowly oscillating local rotation. All motion is a sum
of low-frequency sinusoids, so positions are smooth and accelerations (their
second time derivative, world frame, gravity removed) are a few m/s².

Output `imu_raw [L,6,12]` float32: per sensor acc (3) then row-major R (9),
R = sensor-to-world, orthonormal to float precision (built in float64).

    python3 synth.py --frames 317 --seed 7 --out sample_imu.safetensors
"""
import argparse
import json
import math
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import safetensors_io  # noqa: E402

FPS = 60.0
# Sensor offsets from the root in the body frame (m, Y up): root, left/right lower
# leg, left/right wrist, head.
OFFSETS = torch.tensor([[0.0, 0.0, 0.0], [0.1, -0.55, 0.05], [-0.1, -0.55, 0.05],
                        [0.35, -0.05, 0.1], [-0.35, -0.05, 0.1], [0.0, 0.6, 0.0]],
                       dtype=torch.float64)
TERMS = 3   # sinusoids per signal


def so3_exp(w):
    """Rodrigues: axis-angle [...,3] -> rotation [...,3,3] (float64)."""
    theta = w.norm(dim=-1, keepdim=True)[..., None]        # [...,1,1]
    k = w / w.norm(dim=-1, keepdim=True).clamp_min(1e-300)
    K = torch.zeros(*w.shape[:-1], 3, 3, dtype=w.dtype)
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K = K - K.transpose(-1, -2)
    eye = torch.eye(3, dtype=w.dtype).expand_as(K)
    return eye + torch.sin(theta) * K + (1 - torch.cos(theta)) * (K @ K)


class Motion:
    """Random parameters of one motion; evaluates orientations/positions at any t (s)."""

    def __init__(self, seed):
        g = torch.Generator().manual_seed(seed)

        def rand(*shape):
            return torch.rand(*shape, generator=g, dtype=torch.float64)

        def randn(*shape):
            return torch.randn(*shape, generator=g, dtype=torch.float64)

        def sines(n, amp, f_lo, f_hi):
            # amplitudes, frequencies (Hz) and phases for n 3-vector signals
            return (amp * randn(n, TERMS, 3) / math.sqrt(TERMS),
                    f_lo + (f_hi - f_lo) * rand(n, TERMS, 3), 2 * math.pi * rand(n, TERMS, 3))

        self.heading0 = 2 * math.pi * float(rand(1))
        self.turn_rate = 0.3 * float(randn(1))             # rad/s
        self.speed = 0.4 + 0.8 * float(rand(1))            # m/s along the heading
        self.tilt = sines(1, 0.08, 0.2, 0.8)               # body pitch/roll/yaw wobble (rad)
        self.sway = sines(1, 0.04, 0.8, 2.0)               # root sway/bob (m)
        self.local = sines(6, 0.35, 0.2, 1.2)              # per-sensor local rotation (rad)
        self.wiggle = sines(6, 0.06, 0.5, 1.5)             # per-sensor offset wiggle (m)
        self.mount = 0.8 * randn(6, 3)                     # fixed mounting rotations

    @staticmethod
    def _eval(params, t):
        amp, freq, phase = params                          # [n,K,3]
        arg = 2 * math.pi * freq[None] * t[:, None, None, None] + phase[None]
        return (amp[None] * torch.sin(arg)).sum(2)         # [L,n,3]

    def body(self, t):
        heading = self.heading0 + self.turn_rate * t
        yaw = torch.zeros(t.shape[0], 3, dtype=torch.float64)
        yaw[:, 1] = heading
        return so3_exp(yaw) @ so3_exp(self._eval(self.tilt, t)[:, 0])   # [L,3,3]

    def orientations(self, t):
        local = so3_exp(self._eval(self.local, t))                        # [L,6,3,3]
        return self.body(t)[:, None] @ local @ so3_exp(self.mount)[None]

    def positions(self, t):
        heading = self.heading0 + self.turn_rate * t
        # walking: integral of speed * (sin h, 0, cos h) for a constant turn rate
        if abs(self.turn_rate) > 1e-9:
            x = self.speed * (math.cos(self.heading0) - torch.cos(heading)) / self.turn_rate
            z = self.speed * (torch.sin(heading) - math.sin(self.heading0)) / self.turn_rate
        else:
            x = self.speed * math.sin(self.heading0) * t
            z = self.speed * math.cos(self.heading0) * t
        root = torch.stack([x, torch.zeros_like(t) + 1.0, z], -1) + self._eval(self.sway, t)[:, 0]
        offs = OFFSETS[None] + self._eval(self.wiggle, t)
        offs[:, 0] = 0.0
        return root[:, None] + (self.body(t)[:, None] @ offs[..., None]).squeeze(-1)  # [L,6,3]


def generate(frames, seed):
    """imu_raw [frames,6,12] float32. Frame i is at t = i/60 s and does not depend
    on `frames`, so a shorter sequence is a prefix of a longer one."""
    m = Motion(seed)
    t = torch.arange(frames, dtype=torch.float64) / FPS
    h = 1e-3  # central second difference of the smooth position function
    acc = (m.positions(t + h) - 2 * m.positions(t) + m.positions(t - h)) / (h * h)
    R = m.orientations(t)
    return torch.cat([acc, R.reshape(frames, 6, 9)], -1).float()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    torch.manual_seed(a.seed)
    imu_raw = generate(a.frames, a.seed)
    meta = {"imutext.format": "1",
            "imutext.synth": json.dumps({"frames": a.frames, "seed": a.seed, "fps": FPS,
                                         "source": "tools/reference/synth.py (synthetic)"})}
    safetensors_io.save(a.out, {"imu_raw": imu_raw}, meta)
    acc = imu_raw[..., :3].norm(dim=-1)
    print(f"{a.out}: imu_raw {list(imu_raw.shape)}, |acc| mean {acc.mean():.2f} max {acc.max():.2f} m/s²")


if __name__ == "__main__":
    main()
