r"""Pictures of docs/trained-models.md (matplotlib): predicted and true skeletons side
by side for chosen frames, the per-sensor uncertainty over time as a heat map (the
paper's Fig. 7), and an animated GIF of the truth and reconstructions in 3D.

    python3 pictures.py --seq DIR --pred NAME=OUT.safetensors [--pred …] --frames 300,900 \
        --skeleton-png skeletons.png --sigma-png sigma.png --sigma-from OUT.safetensors

DIR is a motion.py output (truth.safetensors, labels.json); each OUT an `imutext run`
output for DIR/imu.safetensors (offline runs: the *_smoothed positions are drawn).
Skeletons are the 15 regressed joints plus the pelvis, in the pelvis frame, seen from
the side (forward to the right, up), so sitting and standing differ at a glance. The
heat map shows u_k, the sum of sensor k's 12 σ (the UGSA divisor), per frame.

Animation (`--anim-gif`; with or without the pictures above):

    python3 pictures.py --seq DIR --anim-truth T.smpl.safetensors \
        --anim-pred NAME=P.smpl.safetensors [--anim-pred …] --anim-frames A:B \
        [--anim-fps 20] [--anim-dpi 60] [--anim-root own|truth] --anim-gif motion.gif

Each file is an `imutext export --format smpl` output (`joints [L,24,3]`, world
positions in SPEC §7's W); T is the truth's (`imutext export --poses DIR/truth.safetensors`),
each P a reconstruction's (exported with `--skeleton DIR/truth.safetensors`, so the
bodies share the subject's bone lengths). One 3D panel per body (truth first), all
with the same camera: centred on the truth's pelvis (it follows the truth when it
walks), seen from the front left and above (orthographic), a 0.5 m floor grid at
y = 0 and W's axes x, y, z (0.3 m) at its corner. W's axes are mapped to matplotlib's as
(X, Y, Z) = (z, x, y): y, the world's up, is the vertical and the map is a rotation
(a cyclic permutation), so the body is not mirrored (a body facing the viewer has its
left, +x, on the viewer's right); the body's left limbs are blue, its right red, the
spine and head black. Frames A…B−1 (60 Hz) are drawn every 60/fps-th, so the GIF plays
in real time (GIF delays are whole centiseconds: 20 or 10 fps are exact). The title
shows the frame, its time from the sequence start and the frame's label (the text of
DIR/labels.json's frame labels covering it, else the truth's motion kind). `--anim-root truth` puts every
body's pelvis at the truth's (the pose alone; default `own`: each body where its
integrated root velocity took it). Deterministic: the same inputs give the same GIF.
"""
import argparse
import json
import sys
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import animation  # noqa: E402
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


SIDE_COLOR = {**{j: "tab:blue" for j in motion.LEFT}, **{j: "tab:red" for j in motion.RIGHT}}
GRID_STEP = 0.5            # floor grid spacing (m)
ZOOM = 1.25                # the 3D box fills the panel (matplotlib leaves a wide margin)


def world_to_mpl(p):
    """Points in W (x left, y up, z forward) -> matplotlib's (X, Y, Z) = (z, x, y): y,
    the world's up, on the vertical axis; a cyclic permutation of the axes, i.e. a
    rotation (determinant +1), so right-handedness is kept and nothing is mirrored."""
    return np.asarray(p)[..., [2, 0, 1]]


def load_joints(path):
    """`joints [L,24,3]` (world positions) of an `imutext export --format smpl` output."""
    out, _ = safetensors_io.load(path)
    return out["joints"].numpy().astype(np.float64)


def frame_labels(seq, L):
    """The label of each of L frames: the text of DIR/labels.json's frame labels (spans
    in frames or seconds) covering it, else the truth's motion kind."""
    truth, meta = safetensors_io.load(f"{seq}/truth.safetensors")
    kinds = json.loads(meta["imutext.kinds"])
    names = [kinds[k] for k in truth["kind"].numpy()[:L]]
    path = Path(seq) / "labels.json"
    if path.exists():
        spans = [[] for _ in range(L)]
        for lab in json.loads(path.read_text()):
            if "start" in lab or "start_s" in lab:
                a = lab["start"] if "start" in lab else round(lab["start_s"] * motion.FPS)
                b = lab["end"] if "end" in lab else round(lab["end_s"] * motion.FPS)
                for t in range(max(a, 0), min(b, L)):
                    spans[t].append(lab["text"])
        names = [" / ".join(sp) if sp else n for sp, n in zip(spans, names)]
    return names


def make_animation(bodies, labels, frames, root="own", dpi=60, radius=0.75,
                   elev=18.0, azim=35.0):
    """bodies: [(name, joints [L,24,3] in W)], the truth first (the camera follows its
    pelvis); labels: per frame; frames: the frame indices drawn, in order. Returns
    (fig, update, lines): update(i) draws frames[i] (FuncAnimation's func);
    lines[b][j-1] is body b's bone from joint PARENTS[j] to j (matplotlib coordinates)."""
    truth = bodies[0][1]
    if root == "truth":
        bodies = [(n, J - J[:, :1] + truth[:, :1]) for n, J in bodies]
    n = len(bodies)
    fig = plt.figure(figsize=(2.7 * n, 3.0), dpi=dpi)
    fig.patch.set_facecolor("white")
    title = fig.text(0.5, 0.975, "", ha="center", va="top", fontsize=10)
    zlo, zhi = -0.3, 1.8                    # m, W y: the floor at 0, room for a body that sank
    ngrid = int(2 * radius / GRID_STEP) + 2
    axes, lines, grids, triads = [], [], [], []
    for b, (name, _) in enumerate(bodies):
        ax = fig.add_axes([b / n, -0.04, 1.0 / n, 1.0], projection="3d")
        ax.set_axis_off()
        ax.set_box_aspect((2 * radius, 2 * radius, zhi - zlo), zoom=ZOOM)
        ax.view_init(elev=elev, azim=azim)
        ax.set_proj_type("ortho")
        ax.set_zlim(zlo, zhi)
        ax.text2D(0.5, 0.9, name, transform=ax.transAxes, ha="center", fontsize=9)
        grids.append([ax.plot([], [], [], color="0.7", lw=0.8)[0] for _ in range(2 * ngrid)])
        triads.append([ax.plot([], [], [], color=c, lw=1.2)[0] for c in ("tab:blue", "0.3", "tab:green")]
                      + [ax.text(0, 0, 0, t, fontsize=7) for t in ("x", "y", "z")])
        lines.append([ax.plot([], [], [], color=SIDE_COLOR.get(j, "black"), lw=2, solid_capstyle="round")[0]
                      for j in range(1, 24)])
        axes.append(ax)

    def update(i):
        f = frames[i]
        title.set_text(f"frame {f}   {f / motion.FPS:5.2f} s   label: {labels[f]}")
        cx, cz = truth[f, 0, 0], truth[f, 0, 2]
        gx = GRID_STEP * np.arange(np.ceil((cx - radius) / GRID_STEP), np.floor((cx + radius) / GRID_STEP) + 1)
        gz = GRID_STEP * np.arange(np.ceil((cz - radius) / GRID_STEP), np.floor((cz + radius) / GRID_STEP) + 1)
        segs = ([((x, 0, cz - radius), (x, 0, cz + radius)) for x in gx]
                + [((cx - radius, 0, z), (cx + radius, 0, z)) for z in gz])
        o = np.array([cx - 0.9 * radius, 0.0, cz + 0.5 * radius])   # the axes of W (0.3 m), the grid's left corner
        for ax, body_lines, grid, triad, (_, J) in zip(axes, lines, grids, triads, bodies):
            ax.set_xlim(cz - radius, cz + radius)       # matplotlib X = W z
            ax.set_ylim(cx - radius, cx + radius)       # matplotlib Y = W x
            for k, line in enumerate(grid):
                if k < len(segs):
                    q = world_to_mpl(np.array(segs[k]))
                    line.set_data_3d(q[:, 0], q[:, 1], q[:, 2])
                else:
                    line.set_data_3d([], [], [])
            for a in range(3):
                q = world_to_mpl(np.array([o, o + 0.3 * np.eye(3)[a]]))
                triad[a].set_data_3d(q[:, 0], q[:, 1], q[:, 2])
                e = world_to_mpl(o + 0.36 * np.eye(3)[a])
                triad[3 + a].set_position((e[0], e[1]))
                triad[3 + a].set_3d_properties(e[2], None)
            P = world_to_mpl(J[f])
            for j, line in zip(range(1, 24), body_lines):
                q = P[[motion.PARENTS[j], j]]
                line.set_data_3d(q[:, 0], q[:, 1], q[:, 2])
        return []

    return fig, update, lines


def write_animation(a):
    bodies = [("truth", load_joints(a.anim_truth))]
    for spec in a.anim_pred:
        name, path = spec.split("=", 1)
        bodies.append((name, load_joints(path)))
    L = min(J.shape[0] for _, J in bodies)
    lo, hi = (int(x) for x in a.anim_frames.split(":"))
    if not 0 <= lo < hi <= L:
        sys.exit(f"pictures.py: --anim-frames {a.anim_frames} outside 0:{L}")
    if a.anim_fps <= 0 or motion.FPS % a.anim_fps:
        sys.exit(f"pictures.py: --anim-fps {a.anim_fps} must divide {motion.FPS}")
    frames = list(range(lo, hi, motion.FPS // a.anim_fps))
    fig, update, _ = make_animation(bodies, frame_labels(a.seq, L), frames, a.anim_root, a.anim_dpi)
    anim = animation.FuncAnimation(fig, update, frames=len(frames), interval=1000 / a.anim_fps, repeat=False)
    anim.save(a.anim_gif, writer=animation.PillowWriter(fps=a.anim_fps), dpi=a.anim_dpi)
    plt.close(fig)
    print(f"wrote {a.anim_gif}: {len(frames)} frames at {a.anim_fps} fps ({len(frames) / a.anim_fps:g} s), "
          f"{Path(a.anim_gif).stat().st_size} bytes")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seq", required=True, help="motion.py output directory (truth.safetensors, labels.json)")
    ap.add_argument("--pred", action="append", help="NAME=OUT.safetensors")
    ap.add_argument("--frames", help="comma-separated frame indices")
    ap.add_argument("--skeleton-png")
    ap.add_argument("--sigma-from")
    ap.add_argument("--sigma-png")
    g = ap.add_argument_group("animation")
    g.add_argument("--anim-gif", help="write the animation here (GIF)")
    g.add_argument("--anim-truth", help="the truth's `imutext export --format smpl` output")
    g.add_argument("--anim-pred", action="append", default=[],
                   help="NAME=P.smpl.safetensors, a reconstruction's export (repeat: one panel each)")
    g.add_argument("--anim-frames", help="A:B, the frames A..B-1 (60 Hz)")
    g.add_argument("--anim-fps", type=int, default=20,
                   help="GIF frame rate, a divisor of 60 (every 60/fps-th frame: real time; "
                        "GIF delays are whole centiseconds, so 20 or 10 play exactly; default 20)")
    g.add_argument("--anim-dpi", type=int, default=60, help="pixels per inch (figure 2.7 x 3.0 in per panel; default 60)")
    g.add_argument("--anim-root", choices=["own", "truth"], default="own",
                   help="own: each body where its export put it (default); truth: every pelvis at the truth's")
    a = ap.parse_args(argv)
    static = [a.pred, a.frames, a.skeleton_png, a.sigma_from, a.sigma_png]
    if any(static) and not all(static):
        ap.error("the pictures need --pred, --frames, --skeleton-png, --sigma-from and --sigma-png")
    if a.anim_gif and not (a.anim_truth and a.anim_frames):
        ap.error("--anim-gif needs --anim-truth and --anim-frames")
    if not any(static) and not a.anim_gif:
        ap.error("nothing to draw: give the pictures' options, --anim-gif, or both")
    if a.anim_gif:
        write_animation(a)
    if not any(static):
        return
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
