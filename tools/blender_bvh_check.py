"""Loads a BVH written by `imutext export --format bvh` with Blender's own BVH importer,
as a user's File > Import > Motion Capture (.bvh) does (its default axes: the file's
y up and −z forward become Blender's z up), and checks it against joint positions
given in SPEC §7's W (y up): a safetensors file's `joints [L,24,3]` (imutext's forward
kinematics from `imutext export --format smpl`, or motion.py's own positions from
`motion.py --joints`). 24 bones, L frames at 60 fps, every joint's world position in
every frame within 1 mm; with --upright also the body upright: the head above the
pelvis in Blender's z up on every frame (not for the README main job's poses: random
weights on a synthetic IMU sample draw no body).

    blender -b --factory-startup --python-exit-code 1 -P tools/blender_bvh_check.py -- \\
        POSES.bvh WANT.safetensors [--upright] [--also SMPL.safetensors] [--follows TRUTH.safetensors]

--also: that file's joints must equal WANT's within 1 mm too (an SMPL export of the
truth against motion.py's positions). --follows: the BVH's pelvis path must follow
TRUTH's (its joints' pelvis) in heading: over each second in which the truth's pelvis
moves more than 0.3 m horizontally, the angle between the two horizontal displacements,
median at most 15° and 90th percentile at most 30°.
"""
import json
import struct
import sys

import bpy
import numpy as np
from bpy_extras.io_utils import axis_conversion

ORDER = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "L_Knee", "R_Knee", "Spine2", "L_Ankle", "R_Ankle",
         "Spine3", "L_Foot", "R_Foot", "Neck", "L_Collar", "R_Collar", "Head", "L_Shoulder",
         "R_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist", "L_Hand", "R_Hand"]


def read_f32(path, name):
    """One F32 tensor of a safetensors file (8-byte header length, JSON header, data)."""
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        data = f.read()
    if name not in header:
        raise SystemExit(f"{path}: no tensor {name!r}")
    t = header[name]
    if t["dtype"] != "F32":
        raise SystemExit(f"{path}: {name} is {t['dtype']}, expected F32")
    a, b = t["data_offsets"]
    return np.frombuffer(data[a:b], dtype="<f4").reshape(t["shape"]).astype(np.float64)


def parse(argv):
    args = argv[argv.index("--") + 1:]
    opts = {"--also": None, "--follows": None, "--upright": False}
    pos = []
    while args:
        a = args.pop(0)
        if a == "--upright":
            opts[a] = True
        elif a in opts:
            if not args:
                raise SystemExit(f"{a} needs a file")
            opts[a] = args.pop(0)
        else:
            pos.append(a)
    if len(pos) != 2:
        raise SystemExit("usage: ... -- POSES.bvh WANT.safetensors [--upright] [--also SMPL] [--follows TRUTH]")
    return pos[0], pos[1], opts["--also"], opts["--follows"], opts["--upright"]


def import_bvh(path):
    """The BVH through Blender's importer with its default axes; the armature and its
    keyed frames."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    # Debian 12's Blender 3.4 importer opens the file with mode 'rU', which Python 3.11
    # refuses ("invalid mode: 'rU'"); give its module an open() without the 'U'. The
    # parsing and the armature/action building are still the importer's own.
    import builtins
    from io_anim_bvh import import_bvh as mod
    mod.open = lambda f, mode="r", *a, **k: builtins.open(f, mode.replace("U", ""), *a, **k)
    bpy.ops.import_anim.bvh(filepath=path, global_scale=1.0, frame_start=1, use_fps_scale=False,
                            update_scene_fps=True, update_scene_duration=True, rotate_mode="NATIVE")
    scene = bpy.context.scene
    arm = next(o for o in scene.objects if o.type == "ARMATURE")
    # Frames keyed in the imported action (the importer's scene duration, frame_start +
    # count, is one frame longer than the data).
    keyed = sorted({int(round(k.co[0])) for fc in arm.animation_data.action.fcurves for k in fc.keyframe_points})
    if keyed and keyed != list(range(keyed[0], keyed[0] + len(keyed))):
        raise SystemExit(f"BVH check FAILED: keyed frames are not consecutive: {keyed[:5]}...")
    return scene, arm, keyed


def main():
    bvh, want_path, also, follows, upright = parse(sys.argv)
    want = read_f32(want_path, "joints")  # [L, 24, 3] in W (y up)
    scene, arm, keyed = import_bvh(bvh)
    bones = arm.pose.bones
    frames = len(keyed)
    print(f"blender {bpy.app.version_string}: {len(bones)} bones, {frames} frames, {scene.render.fps} fps")
    errors = []
    if len(bones) != want.shape[1]:
        errors.append(f"{len(bones)} bones, expected {want.shape[1]}")
    if frames != want.shape[0]:
        errors.append(f"{frames} frames, expected {want.shape[0]}")
    if scene.render.fps != 60:
        errors.append(f"{scene.render.fps} fps, expected 60")
    names = [b.name for b in bones]
    if sorted(names) != sorted(ORDER):
        errors.append(f"bone names {names}")
    if errors:
        raise SystemExit("BVH check FAILED: " + "; ".join(errors))
    # W → Blender's world, as the importer's default axes convert it.
    C = np.array(axis_conversion(from_forward="-Z", from_up="Y").to_3x3())
    got = np.zeros_like(want)
    for f in range(frames):
        scene.frame_set(keyed[0] + f)
        for j, name in enumerate(ORDER):
            got[f, j] = arm.matrix_world @ bones[name].head
    d = np.linalg.norm(got - want @ C.T, axis=-1)
    f, j = np.unravel_index(np.argmax(d), d.shape)
    print(f"largest joint position difference {d.max() * 1000:.4f} mm (frame {f}, {ORDER[j]})")
    if d.max() > 1e-3:
        errors.append(f"joint positions differ by {d.max() * 1000:.3f} mm > 1 mm at frame {f}, {ORDER[j]}")
    rise = got[:, ORDER.index("Head"), 2] - got[:, 0, 2]
    print(f"head above pelvis (Blender z): min {rise.min():.3f} m, frame {int(np.argmin(rise))}")
    if upright and rise.min() <= 0:
        errors.append(f"the head is not above the pelvis at frame {int(np.argmin(rise))} ({rise.min():.3f} m)")
    if also:
        other = read_f32(also, "joints")
        if other.shape != want.shape:
            errors.append(f"{also}: joints {other.shape}, expected {want.shape}")
        else:
            e = np.linalg.norm(other - want, axis=-1).max()
            print(f"{also}: largest joint difference from {want_path} {e * 1000:.4f} mm")
            if e > 1e-3:
                errors.append(f"{also} differs from {want_path} by {e * 1000:.3f} mm > 1 mm")
    if follows:
        truth = read_f32(follows, "joints")[:, 0] @ C.T          # the truth's pelvis in Blender's world
        if truth.shape[0] != frames:
            errors.append(f"{follows}: {truth.shape[0]} frames, the BVH {frames}")
        else:
            angles = []
            for s in range(0, frames - 60, 60):
                a, b = truth[s + 60, :2] - truth[s, :2], got[s + 60, 0, :2] - got[s, 0, :2]
                if np.linalg.norm(a) > 0.3:
                    c = a @ b / (np.linalg.norm(a) * max(np.linalg.norm(b), 1e-9))
                    angles.append(float(np.degrees(np.arccos(np.clip(c, -1, 1)))))
            if not angles:
                errors.append(f"{follows}: the truth's pelvis never moves 0.3 m in a second: nothing to follow")
            else:
                med, p90 = float(np.median(angles)), float(np.percentile(angles, 90))
                print(f"pelvis heading against {follows}: {len(angles)} moving seconds, median {med:.1f} deg, "
                      f"90th percentile {p90:.1f} deg")
                if med > 15 or p90 > 30:
                    errors.append(f"the pelvis path does not follow the truth's heading (median {med:.1f} deg > 15 "
                                  f"or 90th percentile {p90:.1f} deg > 30)")
    if errors:
        raise SystemExit("BVH check FAILED: " + "; ".join(errors))
    print("BVH check passed")


main()
