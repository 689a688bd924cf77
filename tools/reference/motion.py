"""Synthetic motion world with ground truth: a kinematic SMPL-hierarchy skeleton,
procedural clips of 13 kinds with text labels, and the six IMUs synthesised from it.

Not a recording: every sequence is made here from a seed. The skeleton has SMPL's 24
joints and parents with adult rest offsets (OFFSETS, metres, T-pose: every global
rotation is the identity), scaled per subject by U(0.9, 1.1) overall times U(0.97,
1.03) per limb segment (left and right alike). World frame W of SPEC §7: SMPL's own,
right-handed, y up, metres, 60 Hz; the rest T-pose faces +z with the body's left at
+x (left × up = forward). The joint angles of the clips are anatomical (`euler`), so
no clip is written in any other frame.

A sequence is a chain of clips (KINDS; sitting is entered by "sit down" and left by
"stand up"), each with random duration, speed, amplitude, heading and style, and a
0.4 s smoothstep cross-fade of the joint angles between consecutive clips. Joint
local rotations are anatomical angles (α, β, γ) per joint (`euler`); the pelvis height
keeps the lowest foot on the floor (a soft minimum with 1 cm temperature, so it
is smooth), plus the flight of a jump; the pelvis moves along its heading.

IMUs (SPEC §1 raw form, `imu_raw [L,6,12]`): sensor s sits at a fixed point of its
bone (pelvis, left/right lower leg, left/right forearm, head; SENSOR_BONE); its
orientation is the bone's global rotation; its acceleration is the central second
difference of its world position over ±ACC_N frames,
a(t) = (p(t+n) + p(t−n) − 2p(t))·(60/n)², n = 2 (a little smoothing, as TransPose's
synthesis does with n = 4). Frames −n…−1 and L…L+n−1 are simulated too, so every
frame has a full stencil. Gravity is not added (SPEC §1: world-frame acceleration with
gravity removed). Noise, off by default: `--acc-noise A` adds N(0, A²) m/s² per
axis, `--rot-noise D` multiplies each orientation by a rotation of N(0, D²) degrees
per axis (axis-angle).

`--mounting`: every sensor gets a fixed uniformly random mounting rotation (device
to bone, R_IS = R_WB · R_SBᵀ, device world = body world) and the sequence starts
with one second of still T-pose facing +z (bone rotations identity, as
model/drivers/calibration.h's T-pose step expects); its frames have kind "t-pose".

Ground truth (SPEC §7 meaning, R_root = the true pelvis rotation): `rot6d [L,15,6]`
the first two columns of R_rootᵀ R_j, `pos [L,15,3]` = R_rootᵀ (p_j − p_root) in m,
`root_vel [L,3]` = R_rootᵀ (p_root(t+1) − p_root(t))·60, `kind [L]` I32 (metadata
`imutext.kinds`: the names, in index order), and the whole motion: `root_rotmat
[L,3,3]` (R_root), `root_pos [L,3]` (p_root, m), `offsets [24,3]` (the subject's rest
offsets), with --joints also `joints [L,24,3]` (every joint's world position). Labels (`labels.json`, the list form
`imutext run --labels` reads): one frame label per clip, span [start, end) in
frames, text = the kind's name; one sequence label, the kind with the most frames.

    python3 motion.py --seed N --seconds S [--mounting] [--acc-noise A] [--rot-noise D] [--joints] --out DIR
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import safetensors_io  # noqa: E402

FPS = 60
ACC_N = 2          # second-difference half width (frames)
BLEND = 24         # cross-fade frames between clips (0.4 s)

PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21]
# Rest (T-pose) offset of each joint from its parent, metres, in W: x left, y up, z forward.
OFFSETS = np.array([
    [0, 0, 0],            # 0 pelvis
    [0.06, -0.09, -0.01],  # 1 left hip
    [-0.06, -0.09, -0.01],  # 2 right hip
    [0, 0.11, -0.02],     # 3 spine1
    [0.04, -0.38, 0],     # 4 left knee
    [-0.04, -0.38, 0],    # 5 right knee
    [0, 0.135, 0.01],     # 6 spine2
    [0, -0.40, -0.04],    # 7 left ankle
    [0, -0.40, -0.04],    # 8 right ankle
    [0, 0.055, 0],        # 9 spine3
    [0, -0.06, 0.12],     # 10 left foot
    [0, -0.06, 0.12],     # 11 right foot
    [0, 0.21, -0.03],     # 12 neck
    [0.08, 0.12, -0.01],  # 13 left collar
    [-0.08, 0.12, -0.01],  # 14 right collar
    [0, 0.09, 0.05],      # 15 head
    [0.12, 0.04, -0.01],  # 16 left shoulder
    [-0.12, 0.04, -0.01],  # 17 right shoulder
    [0.26, 0, 0],         # 18 left elbow
    [-0.26, 0, 0],        # 19 right elbow
    [0.25, 0, 0],         # 20 left wrist
    [-0.25, 0, 0],        # 21 right wrist
    [0.08, 0, 0],         # 22 left hand
    [-0.08, 0, 0],        # 23 right hand
], dtype=np.float64)
# Limb segments that get one shared length factor (left and right alike).
SEGMENTS = [[1, 2], [4, 5], [7, 8], [10, 11], [3, 6, 9], [12, 15], [13, 14], [16, 17],
            [18, 19], [20, 21], [22, 23]]
JOINTS = [1, 2, 3, 4, 5, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19]   # SPEC §2 joints
LEFT = [1, 4, 7, 10, 13, 16, 18, 20, 22]
RIGHT = [2, 5, 8, 11, 14, 17, 19, 21, 23]
FEET = [7, 8, 10, 11]
# Sensor s: the joint whose global rotation is its orientation, and its point in that
# bone's frame (lower legs at 60 % of the shank, forearms just above the wrist).
SENSOR_BONE = [0, 4, 5, 18, 19, 15]
SENSOR_POINT = np.array([[0, 0, -0.10], [0, -0.22, 0.05], [0, -0.22, 0.05],
                         [0.22, 0.03, 0], [-0.22, 0.03, 0], [0, 0.12, 0.02]])

KINDS = ["walk", "jog", "turn in place", "stand still", "sit down", "sit still", "stand up",
         "squat", "wave left hand", "wave right hand", "raise both arms", "bend forward",
         "jump", "t-pose"]
K = {name: i for i, name in enumerate(KINDS)}
STANDING = ["walk", "jog", "turn in place", "stand still", "sit down", "squat", "wave left hand",
            "wave right hand", "raise both arms", "bend forward", "jump"]
STAND_P = np.array([3, 2, 1.5, 2.5, 2.5, 1, 1, 1, 1, 1, 1])
DURATION = {"walk": (3, 8), "jog": (3, 6), "turn in place": (2, 4), "stand still": (2, 6),
            "sit down": (1.2, 2), "sit still": (3, 8), "stand up": (1.2, 2), "squat": (3, 7),
            "wave left hand": (2, 5), "wave right hand": (2, 5), "raise both arms": (3, 6),
            "bend forward": (3, 6), "jump": (2.5, 5), "t-pose": (1, 1)}
DEG = np.pi / 180


# ---------------------------------------------------------------------------
# Rotations (float64).

def rot_axis(axis, a):
    """Rotation by angles a [...] about axis 0/1/2 -> [...,3,3]."""
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(np.shape(a) + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1
    R[..., i, i], R[..., j, j] = c, c
    R[..., i, j], R[..., j, i] = -s, s
    return R


def euler(ang):
    """Joint local rotation from anatomical angles ang [...,3] = (α, β, γ): α > 0 swings
    a limb forward about the left axis (hip flexion), β > 0 lowers a left arm held out
    (about the forward axis), γ twists about the up axis. In right-handed W (x left,
    y up, z forward) a forward swing about +x is a negative angle, so the rotation is
    Ry(−γ)·Rx(−α)·Rz(−β) (the order: twist outermost, then flexion, then abduction)."""
    return rot_axis(1, -ang[..., 2]) @ rot_axis(0, -ang[..., 0]) @ rot_axis(2, -ang[..., 1])


def so3_exp(w):
    """Rodrigues: axis-angle [...,3] -> [...,3,3]."""
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    k = w / np.maximum(np.linalg.norm(w, axis=-1, keepdims=True), 1e-300)
    Kx = np.zeros(w.shape[:-1] + (3, 3))
    Kx[..., 0, 1], Kx[..., 0, 2], Kx[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    Kx[..., 1, 0], Kx[..., 2, 0], Kx[..., 2, 1] = k[..., 2], -k[..., 1], k[..., 0]
    return np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * (Kx @ Kx)


def random_rotation(rng):
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


# ---------------------------------------------------------------------------
# Skeleton.

def subject_offsets(rng):
    """OFFSETS scaled by U(0.9,1.1) overall and U(0.97,1.03) per segment."""
    off = OFFSETS * rng.uniform(0.9, 1.1)
    for seg in SEGMENTS:
        off[seg] *= rng.uniform(0.97, 1.03)
    return off


def forward_kinematics(local, offsets, root_pos):
    """local [N,24,3,3] rotations, offsets [24,3], root_pos [N,3] -> global R [N,24,3,3], p [N,24,3]."""
    N = local.shape[0]
    R = np.zeros((N, 24, 3, 3))
    p = np.zeros((N, 24, 3))
    R[:, 0], p[:, 0] = local[:, 0], root_pos
    for j in range(1, 24):
        q = PARENTS[j]
        R[:, j] = R[:, q] @ local[:, j]
        p[:, j] = p[:, q] + R[:, q] @ offsets[j]
    return R, p


# ---------------------------------------------------------------------------
# Clips. Each returns, for times tau [n] (s, from the clip start; past the end a
# one-shot clip holds its last pose), joint angles [n,24,3] (left side written,
# mirrored for the right), forward speed [n] (m/s), yaw rate [n] (rad/s) and jump
# lift [n] (m).

def smoothstep(x):
    x = np.clip(x, 0, 1)
    return x * x * (3 - 2 * x)


def sides(ang, joint_left, value_left, value_right=None):
    """Write left joint angles and their mirror (α kept, β and γ negated) to the right."""
    jr = RIGHT[LEFT.index(joint_left)]
    ang[:, joint_left] = value_left
    vr = value_left if value_right is None else value_right
    ang[:, jr] = vr * np.array([1, -1, -1])


def neutral(n, st):
    """Standing pose with the subject's style: arms down, elbows and knees slightly bent."""
    ang = np.zeros((n, 24, 3))
    sides(ang, 16, np.array([st["arm_fwd"], st["arm_down"], 0]))
    sides(ang, 18, np.array([0, 0, st["elbow"]]))
    ang[:, 0, 0] = st["pelvis_tilt"]
    sides(ang, 1, np.array([st["hip"] - st["pelvis_tilt"], 0, 0]))
    sides(ang, 4, np.array([-st["knee"], 0, 0]))
    return ang


def still_style(rng, st):
    """Arm and leg details shared by the two still kinds (so the arms tell nothing)."""
    st = dict(st)
    st.update(arm_fwd=rng.uniform(0, 25) * DEG, elbow=rng.uniform(5, 60) * DEG,
              pelvis_tilt=rng.uniform(-4, 4) * DEG, hip=rng.uniform(-3, 5) * DEG,
              knee=rng.uniform(0, 6) * DEG)
    return st


def make_clip(kind, dur, rng, st):
    """A clip function tau -> (ang, speed, yaw_rate, lift) for one kind."""
    f = None
    sgn = rng.choice([-1, 1])
    if kind in ("stand still", "sit still"):
        st = still_style(rng, st)
        fr, amp = rng.uniform(0.15, 0.4), rng.uniform(1, 3) * DEG
        sit_h = rng.uniform(80, 95) * DEG
        shank = rng.uniform(-6, 6) * DEG

        def f(t):
            n = len(t)
            a = neutral(n, st)
            sway = amp * np.sin(2 * np.pi * fr * t)
            a[:, 3, 0] += sway
            a[:, 15, 0] += 1.5 * sway
            a[:, 15, 2] += 2 * amp * np.sin(2 * np.pi * fr * 0.7 * t + 1)
            if kind == "sit still":
                sides(a, 1, np.stack([np.full(n, sit_h - st["pelvis_tilt"]), 0 * t, 0 * t], -1))
                sides(a, 4, np.stack([np.full(n, shank - sit_h), 0 * t, 0 * t], -1))
            return a, 0 * t, 0 * t, 0 * t
    elif kind in ("walk", "jog", "turn in place"):
        jog = kind == "jog"
        turn = kind == "turn in place"
        fr = rng.uniform(1.3, 1.5) if jog else rng.uniform(0.8, 1.0)
        stride = rng.uniform(1.6, 2.0) if jog else rng.uniform(1.2, 1.6)
        hipA = (rng.uniform(22, 30) if jog else rng.uniform(18, 28) if not turn else rng.uniform(6, 12)) * DEG
        kneeA = (rng.uniform(60, 90) if jog else rng.uniform(40, 60) if not turn else rng.uniform(15, 30)) * DEG
        armA = (rng.uniform(25, 40) if jog else rng.uniform(10, 30)) * DEG
        elbow = (rng.uniform(75, 95) if jog else rng.uniform(5, 25)) * DEG
        lean = (rng.uniform(5, 12) if jog else rng.uniform(0, 4)) * DEG
        yaw = (sgn * rng.uniform(40, 90) if turn else rng.uniform(-20, 20)) * DEG

        def f(t):
            n = len(t)
            ph = 2 * np.pi * fr * t
            a = neutral(n, st)
            a[:, 0, 2] = 5 * DEG * np.sin(ph)          # pelvis twist
            a[:, 3, 2] = -4 * DEG * np.sin(ph)
            a[:, 3, 0] = -lean
            for side, s in ((1, 1), (2, -1)):
                hip = s * hipA * np.sin(ph) + st["hip"] - st["pelvis_tilt"]
                # the knee bends in the swing phase, which follows the hip's forward swing
                knee = -(0.1 * kneeA + kneeA * np.maximum(0, np.sin(ph + (0 if s > 0 else np.pi) + 0.6)))
                a[:, side, 0], a[:, side + 3, 0] = hip, knee
                a[:, side + 15, 0] = -s * armA * np.sin(ph)
            a[:, 18, 2], a[:, 19, 2] = elbow, -elbow
            speed = 0 * t if turn else np.full(n, fr * stride)
            return a, speed, np.full(n, yaw), 0 * t
    elif kind in ("sit down", "stand up"):
        st = still_style(rng, st)
        sit_h = rng.uniform(80, 95) * DEG
        shank = rng.uniform(-6, 6) * DEG
        rng_lean = rng.uniform(15, 30) * DEG

        def f(t):
            n = len(t)
            s = smoothstep(t / dur)
            s = s if kind == "sit down" else 1 - s
            a = neutral(n, st)
            lean = rng_lean * np.sin(np.pi * smoothstep(t / dur))
            a[:, 0, 0] += -lean
            a[:, 3, 0] += -0.5 * lean
            hip = s * (sit_h - st["pelvis_tilt"]) + lean + (1 - s) * (st["hip"] - st["pelvis_tilt"])
            knee = s * (shank - sit_h) - (1 - s) * st["knee"] - 0.5 * lean
            sides(a, 1, np.stack([hip, 0 * t, 0 * t], -1))
            sides(a, 4, np.stack([knee, 0 * t, 0 * t], -1))
            return a, 0 * t, 0 * t, 0 * t
    elif kind in ("squat", "bend forward", "raise both arms"):
        per = rng.uniform(2, 3.5)
        depth = rng.uniform(0.5, 1.0)

        def f(t):
            n = len(t)
            r = 0.5 - 0.5 * np.cos(2 * np.pi * t / per)
            a = neutral(n, st)
            if kind == "squat":
                tilt = 25 * DEG * depth * r
                a[:, 0, 0] += -tilt
                sides(a, 1, np.stack([a[:, 1, 0] + (90 * DEG * depth) * r + tilt, 0 * t, 0 * t], -1))
                sides(a, 4, np.stack([a[:, 4, 0] - 125 * DEG * depth * r, 0 * t, 0 * t], -1))
                sides(a, 16, np.stack([a[:, 16, 0] + 70 * DEG * depth * r, a[:, 16, 1], 0 * t], -1))
            elif kind == "bend forward":
                D = 90 * DEG * depth * r
                a[:, 0, 0] += -0.4 * D
                for j in (3, 6, 9):
                    a[:, j, 0] += -0.2 * D
                sides(a, 1, np.stack([a[:, 1, 0] + 0.4 * D, 0 * t, 0 * t], -1))
                sides(a, 16, np.stack([a[:, 16, 0] + 0.8 * D, a[:, 16, 1], 0 * t], -1))
            else:
                beta = a[:, 16, 1] - (a[:, 16, 1] + 80 * DEG) * r
                sides(a, 16, np.stack([a[:, 16, 0] * (1 - r), beta, 0 * t], -1))
                sides(a, 18, np.stack([0 * t, 0 * t, a[:, 18, 2] * (1 - r)], -1))
            return a, 0 * t, 0 * t, 0 * t
    elif kind in ("wave left hand", "wave right hand"):
        fr, amp = rng.uniform(1.2, 2.0), rng.uniform(20, 35) * DEG
        raise_t = rng.uniform(0.4, 0.8)

        def f(t):
            n = len(t)
            a = neutral(n, st)
            up = smoothstep(t / raise_t)
            j_sh, j_el = (16, 18) if kind == "wave left hand" else (17, 19)
            m = np.array([1, 1, 1]) if j_sh == 16 else np.array([1, -1, -1])
            sh = a[:, j_sh] * m
            el = a[:, j_el] * m
            sh = sh * (1 - up[:, None]) + up[:, None] * np.array([0, 10 * DEG, 0])
            wave = -(90 * DEG + amp * np.sin(2 * np.pi * fr * t))
            el = el * (1 - up[:, None]) + up[:, None] * np.stack([0 * t, wave, 0 * t], -1)
            a[:, j_sh], a[:, j_el] = sh * m, el * m
            return a, 0 * t, 0 * t, 0 * t
    elif kind == "jump":
        h = rng.uniform(0.15, 0.35)
        tf = 2 * np.sqrt(2 * h / 9.81)
        crouch, land, rest = 0.35, 0.3, rng.uniform(0.3, 0.8)
        cyc = crouch + tf + land + rest

        def f(t):
            n = len(t)
            a = neutral(n, st)
            u = np.mod(t, cyc)
            lu = u - crouch - tf                       # time since landing
            flying = (u >= crouch) & (lu < 0)
            fl = np.clip(u - crouch, 0, tf)
            lift = np.where(flying, 0.5 * 9.81 * fl * (tf - fl), 0.0)   # ballistic, peak h
            # Down and up again before take-off; the same after landing.
            bend = np.where(u < crouch, np.sin(np.pi * u / crouch) ** 2, 0.0)
            bend = np.where((lu >= 0) & (lu < land), np.sin(np.pi * np.clip(lu / land, 0, 1)) ** 2, bend)
            sides(a, 1, np.stack([a[:, 1, 0] + 45 * DEG * bend, 0 * t, 0 * t], -1))
            sides(a, 4, np.stack([a[:, 4, 0] - 80 * DEG * bend, 0 * t, 0 * t], -1))
            a[:, 0, 0] += -15 * DEG * bend
            air = np.where(flying, np.sin(np.pi * fl / tf), 0.0)
            sides(a, 16, np.stack([a[:, 16, 0] - 30 * DEG * bend + 100 * DEG * air, a[:, 16, 1], 0 * t], -1))
            return a, 0 * t, 0 * t, lift
    elif kind == "t-pose":
        def f(t):
            return np.zeros((len(t), 24, 3)), 0 * t, 0 * t, 0 * t
    if f is None:
        raise ValueError(f"unknown kind {kind!r}")
    return f


def plan_clips(rng, frames, mounting):
    """[(kind, start_frame, n_frames)] covering `frames` frames."""
    clips, t, sitting = [], 0, False
    if mounting:
        clips.append(("t-pose", 0, FPS))
        t = FPS
    prev = None
    while t < frames:
        if sitting:
            kind = "stand up" if prev == "sit still" else "sit still"
        else:
            p = STAND_P * np.array([k != prev for k in STANDING])
            kind = str(rng.choice(STANDING, p=p / p.sum()))
        lo, hi = DURATION[kind]
        n = int(round(rng.uniform(lo, hi) * FPS))
        clips.append((kind, t, n))
        sitting = kind in ("sit down", "sit still")
        prev, t = kind, t + n
    return clips


def soft_floor(z, temp=0.01):
    """Soft minimum over the last axis (smooth, within temp·log(4) of the minimum)."""
    m = z.min(-1, keepdims=True)
    return (m - temp * np.log(np.exp(-(z - m) / temp).sum(-1, keepdims=True)))[..., 0]


def generate(seed, seconds, mounting=False, acc_noise=0.0, rot_noise=0.0):
    """One sequence: dict with imu_raw [L,6,12], rot6d, pos, root_vel, kind, labels,
    and internals (global R, p of all frames incl. the ACC_N extra ones at each end)."""
    rng = np.random.default_rng(seed)
    L = int(round(seconds * FPS))
    offsets = subject_offsets(rng)
    style = dict(arm_down=rng.uniform(70, 82) * DEG, arm_fwd=rng.uniform(0, 10) * DEG,
                 elbow=rng.uniform(5, 20) * DEG, pelvis_tilt=rng.uniform(-3, 3) * DEG,
                 hip=rng.uniform(-2, 3) * DEG, knee=rng.uniform(0, 5) * DEG)
    clips = plan_clips(rng, L, mounting)
    n_all = L + 2 * ACC_N
    t_all = np.arange(n_all) - ACC_N                     # frame index of each simulated frame
    ang = np.zeros((n_all, 24, 3))
    speed, yaw_rate, lift = np.zeros(n_all), np.zeros(n_all), np.zeros(n_all)
    kind = np.zeros(L, dtype=np.int32)
    prev_f, prev_start = None, 0
    for ci, (name, start, n) in enumerate(clips):
        f = make_clip(name, n / FPS, rng, style)
        lo = -ACC_N if ci == 0 else start                 # the first and last clips also
        hi = L + ACC_N if ci == len(clips) - 1 else start + n   # fill the extra frames
        sel = (t_all >= lo) & (t_all < hi)
        tt = t_all[sel]
        a, v, y, h = f((tt - start) / FPS)
        if prev_f is not None:  # cross-fade from the previous clip's continuation
            w = smoothstep((tt - start + 1) / (BLEND + 1))[:, None]
            pa, pv, py, ph = prev_f((tt - prev_start) / FPS)
            a = (1 - w[:, :, None]) * pa + w[:, :, None] * a
            v, y, h = [(1 - w[:, 0]) * p + w[:, 0] * c for p, c in ((pv, v), (py, y), (ph, h))]
        ang[sel], speed[sel], yaw_rate[sel], lift[sel] = a, v, y, h
        kind[max(start, 0):min(start + n, L)] = K[name]
        prev_f, prev_start = f, start
    # heading: the facing direction's angle about +y (up), 0 = facing +z, growing to the left
    heading = (0.0 if mounting else rng.uniform(0, 2 * np.pi)) + np.cumsum(yaw_rate) / FPS
    local = euler(ang)
    local[:, 0] = rot_axis(1, heading) @ local[:, 0]
    R, p = forward_kinematics(local, offsets, np.zeros((n_all, 3)))
    floor = soft_floor(p[:, FEET, 1])
    fwd = np.stack([np.sin(heading), 0 * heading, np.cos(heading)], -1)   # Ry(heading)·(0, 0, 1)
    root = np.cumsum(speed[:, None] * fwd, 0) / FPS
    root[:, 1] = -floor + lift
    p = p + root[:, None]
    return synthesize(R, p, kind, clips, offsets, rng, mounting, acc_noise, rot_noise)


def sensor_world(R, p):
    """Sensor orientations [N,6,3,3] and positions [N,6,3] from global bone R, p."""
    Rs = R[:, SENSOR_BONE]
    ps = p[:, SENSOR_BONE] + (Rs @ SENSOR_POINT[None, :, :, None])[..., 0]
    return Rs, ps


def second_difference(ps, n=ACC_N):
    """Central second difference (p(t+n) + p(t−n) − 2p(t))·(FPS/n)² of ps [N,...]
    -> [N−2n,...]: the acceleration of frames n … N−n−1."""
    return (ps[2 * n:] + ps[:-2 * n] - 2 * ps[n:-n]) * (FPS / n) ** 2


def synthesize(R, p, kind, clips, offsets, rng, mounting, acc_noise, rot_noise):
    n = ACC_N
    Rs, ps = sensor_world(R, p)
    acc = second_difference(ps)                          # [L,6,3]
    Rs = Rs[n:-n].copy()
    L = len(kind)
    R, p = R[n:n + L + 1], p[n:n + L + 1]               # frames 0…L (L+1 for the velocity)
    if rot_noise > 0:
        Rs = Rs @ so3_exp(rng.normal(scale=rot_noise * DEG, size=(L, 6, 3)))
    if acc_noise > 0:
        acc = acc + rng.normal(scale=acc_noise, size=acc.shape)
    mount = np.stack([random_rotation(rng) for _ in range(6)]) if mounting else np.tile(np.eye(3), (6, 1, 1))
    Rdev = Rs @ np.swapaxes(mount, -1, -2)              # R_IS = R_WB · R_SBᵀ
    imu_raw = np.concatenate([acc, Rdev.reshape(L, 6, 9)], -1)
    Rr = R[:L, 0]
    RrT = np.swapaxes(Rr, -1, -2)
    Rj = RrT[:, None] @ R[:L, JOINTS]
    rot6d = np.concatenate([Rj[..., :, 0], Rj[..., :, 1]], -1)
    pos = (RrT[:, None] @ (p[:L, JOINTS] - p[:L, :1])[..., None])[..., 0]
    root_vel = (RrT @ (p[1:L + 1, 0] - p[:L, 0])[..., None])[..., 0] * FPS
    counts = np.bincount(kind, minlength=len(KINDS))
    labels = [{"text": name, "group": 1, "start": int(s), "end": int(min(s + m, L))}
              for name, s, m in clips if s < L]
    labels.append({"text": KINDS[int(np.argmax(counts))], "group": 0})
    return {"imu_raw": imu_raw, "rot6d": rot6d, "pos": pos, "root_vel": root_vel, "kind": kind,
            "labels": labels, "R": R[:L], "p": p[:L], "offsets": offsets, "mount": mount,
            "sensor_R": Rs}


def write(seq, out, info, joints=False):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    f32 = lambda a: torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32))  # noqa: E731
    meta = {"imutext.format": "1", "imutext.motion": json.dumps(info)}
    safetensors_io.save(str(out / "imu.safetensors"), {"imu_raw": f32(seq["imu_raw"])}, meta)
    # root_rotmat, root_pos and offsets make the truth a whole motion (`imutext export`
    # animates it on its own subject's skeleton); joints [L,24,3], every world position,
    # is what an export of it is checked against.
    truth = {"rot6d": f32(seq["rot6d"]), "pos": f32(seq["pos"]), "root_vel": f32(seq["root_vel"]),
             "kind": torch.from_numpy(seq["kind"].astype(np.int32)), "root_rotmat": f32(seq["R"][:, 0]),
             "root_pos": f32(seq["p"][:, 0]), "offsets": f32(seq["offsets"])}
    if joints:
        truth["joints"] = f32(seq["p"])
    safetensors_io.save(str(out / "truth.safetensors"), truth, {**meta, "imutext.kinds": json.dumps(KINDS)})
    (out / "labels.json").write_text(json.dumps(seq["labels"], indent=1) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--seconds", type=float, required=True, help="sequence length (s), 20-60 as the issue asks")
    ap.add_argument("--mounting", action="store_true", help="random sensor mounting + 1 s T-pose first")
    ap.add_argument("--acc-noise", type=float, default=0.0, help="acceleration noise std, m/s^2")
    ap.add_argument("--rot-noise", type=float, default=0.0, help="orientation noise std, degrees per axis")
    ap.add_argument("--joints", action="store_true", help="truth also holds joints [L,24,3] (world positions)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    if a.seconds * FPS < 1:
        ap.error("--seconds must give at least one frame")
    seq = generate(a.seed, a.seconds, a.mounting, a.acc_noise, a.rot_noise)
    info = {"seed": a.seed, "seconds": a.seconds, "mounting": a.mounting, "acc_noise": a.acc_noise,
            "rot_noise": a.rot_noise, "source": "tools/reference/motion.py (synthetic, not a recording)"}
    write(seq, a.out, info, a.joints)
    L = len(seq["kind"])
    kinds = ", ".join(f"{KINDS[k]} {c}" for k, c in enumerate(np.bincount(seq["kind"], minlength=len(KINDS))) if c)
    print(f"{a.out}: {L} frames, {len(seq['labels']) - 1} clips; frames per kind: {kinds}")


if __name__ == "__main__":
    main()
