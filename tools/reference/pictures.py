"""Pictures of README "A trained model" (matplotlib): predicted and true skeletons side
by side for chosen frames, and the per-sensor uncertainty over time as a heat map (the
paper's Fig. 7).

    python3 pictures.py --seq DIR --pred NAME=OUT.safetensors [--pred …] --frames 300,900 \
        --skeleton-png skeletons.png --sigma-png sigma.png --sigma-from OUT.safetensors

DIR is a motion.py output (truth.safetensors, labels.json); each OUT an `imutext run`
output for DIR/imu.safetensors (offline runs: the *_smoothed positions are drawn).
Skeletons are the 15 regressed joints plus the pelvis, in the pelvis frame, seen from
the side (forward to the right, up), so sitting and standing differ at a glance. The
heat map shows u_k, the sum of sensor k's 12 σ (the UGSA divisor), per frame.
"""
import argparse
import json
import sys
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import motion  # noqa: E402
import safetensors_io  # noqa: E402

SENSORS = ["pelvis", "left lower leg", "right lower leg", "left wrist", "right wrist", "head"]


def skeleton_points(pos):
    """pos [15,3] (pelvis frame) -> [24,3] with the pelvis at 0 and the joints that are
    not regressed left out (NaN)."""
    p = np.full((24, 3), np.nan)
    p[0] = 0
    p[motion.JOINTS] = pos
    return p


def draw(ax, pos, color, label):
    p = skeleton_points(pos)
    for j in range(1, 24):
        q = motion.PARENTS[j]
        if not (np.isnan(p[j]).any() or np.isnan(p[q]).any()):
            ax.plot([p[q, 2], p[j, 2]], [p[q, 1], p[j, 1]], color=color, lw=2, label=label)
            label = None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seq", required=True)
    ap.add_argument("--pred", action="append", required=True, help="NAME=OUT.safetensors")
    ap.add_argument("--frames", required=True, help="comma-separated frame indices")
    ap.add_argument("--skeleton-png", required=True)
    ap.add_argument("--sigma-from", required=True)
    ap.add_argument("--sigma-png", required=True)
    a = ap.parse_args(argv)
    truth, tmeta = safetensors_io.load(f"{a.seq}/truth.safetensors")
    kinds = json.loads(tmeta["imutext.kinds"])
    kind = truth["kind"].numpy()
    frames = [int(f) for f in a.frames.split(",")]
    preds = []
    for spec in a.pred:
        name, path = spec.split("=", 1)
        out, _ = safetensors_io.load(path)
        preds.append((name, (out["pos_smoothed"] if "pos_smoothed" in out else out["pos"]).numpy()))
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    fig, axes = plt.subplots(1, len(frames), figsize=(2.6 * len(frames), 3.2), squeeze=False)
    for ax, f in zip(axes[0], frames):
        draw(ax, truth["pos"][f].numpy(), "black", "truth")
        for (name, pos), c in zip(preds, colors):
            draw(ax, pos[f], c, name)
        ax.set_title(f"frame {f}: {kinds[kind[f]]}", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(-0.6, 0.8)
        ax.set_ylim(-1.0, 0.8)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("forward (m)", fontsize=8)
    axes[0][0].set_ylabel("up (m)", fontsize=8)
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(a.skeleton_png, dpi=80)

    out, _ = safetensors_io.load(a.sigma_from)
    sigma = out["sigma"].numpy().reshape(-1, 6, 12).sum(-1)    # u_k per frame
    L = sigma.shape[0]
    fig, ax = plt.subplots(figsize=(9, 2.6))
    im = ax.imshow(sigma.T, aspect="auto", cmap="viridis", interpolation="nearest",
                   extent=(0, L / motion.FPS, 5.5, -0.5))
    ax.set_yticks(range(6))
    ax.set_yticklabels(SENSORS, fontsize=7)
    ax.set_xlabel("time (s)", fontsize=8)
    starts = [0] + [t for t in range(1, L) if kind[t] != kind[t - 1]]
    for s, e in zip(starts, starts[1:] + [L]):
        ax.axvline(s / motion.FPS, color="white", lw=0.6)
        if e - s > 90:
            ax.text((s + e) / 2 / motion.FPS, -0.6, kinds[kind[s]], ha="center", va="bottom", fontsize=6)
    fig.colorbar(im, ax=ax, label="u (sum of σ)")
    fig.tight_layout()
    fig.savefig(a.sigma_png, dpi=80)
    print(f"wrote {a.skeleton_png}, {a.sigma_png}")


if __name__ == "__main__":
    main()
