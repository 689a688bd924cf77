"""Loads a BVH written by `imutext export --format bvh` with Blender's own BVH importer
and checks it against imutext's forward kinematics (`imutext export --format smpl`,
tensor `joints [L,24,3]`): 24 bones, L frames at 60 fps, and every joint's world
position in every frame within 1 mm.

    blender -b --factory-startup --python-exit-code 1 -P tools/blender_bvh_check.py -- POSES.bvh SMPL.safetensors
"""
import json
import struct
import sys

import bpy
import numpy as np


def read_f32(path, name):
    """One F32 tensor of a safetensors file (8-byte header length, JSON header, data)."""
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        data = f.read()
    t = header[name]
    if t["dtype"] != "F32":
        raise SystemExit(f"{path}: {name} is {t['dtype']}, expected F32")
    a, b = t["data_offsets"]
    return np.frombuffer(data[a:b], dtype="<f4").reshape(t["shape"])


def main():
    bvh, smpl = sys.argv[sys.argv.index("--") + 1:]
    want = read_f32(smpl, "joints")  # [L, 24, 3], imutext's FK
    bpy.ops.wm.read_factory_settings(use_empty=True)
    # Debian 12's Blender 3.4 importer opens the file with mode 'rU', which Python 3.11
    # refuses ("invalid mode: 'rU'"); give its module an open() without the 'U'. The
    # parsing and the armature/action building are still the importer's own.
    import builtins
    from io_anim_bvh import import_bvh
    import_bvh.open = lambda f, mode="r", *a, **k: builtins.open(f, mode.replace("U", ""), *a, **k)
    # Forward Y, up Z is Blender's own frame: no axis conversion, BVH coordinates as written.
    bpy.ops.import_anim.bvh(filepath=bvh, axis_forward="Y", axis_up="Z", global_scale=1.0, frame_start=1,
                            use_fps_scale=False, update_scene_fps=True, update_scene_duration=True,
                            rotate_mode="NATIVE")
    scene = bpy.context.scene
    arm = next(o for o in scene.objects if o.type == "ARMATURE")
    bones = arm.pose.bones
    # Frames keyed in the imported action (the importer's scene duration, frame_start +
    # count, is one frame longer than the data).
    action = arm.animation_data.action
    keyed = sorted({int(round(k.co[0])) for fc in action.fcurves for k in fc.keyframe_points})
    frames = len(keyed)
    if keyed and keyed != list(range(keyed[0], keyed[0] + frames)):
        raise SystemExit(f"BVH check FAILED: keyed frames are not consecutive: {keyed[:5]}...")
    print(f"blender {bpy.app.version_string}: {len(bones)} bones, {frames} frames, {scene.render.fps} fps")
    errors = []
    if len(bones) != want.shape[1]:
        errors.append(f"{len(bones)} bones, expected {want.shape[1]}")
    if frames != want.shape[0]:
        errors.append(f"{frames} frames, expected {want.shape[0]}")
    if scene.render.fps != 60:
        errors.append(f"{scene.render.fps} fps, expected 60")
    names = [b.name for b in bones]
    worst = (0.0, None)
    if not errors:
        order = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "L_Knee", "R_Knee", "Spine2", "L_Ankle", "R_Ankle",
                 "Spine3", "L_Foot", "R_Foot", "Neck", "L_Collar", "R_Collar", "Head", "L_Shoulder",
                 "R_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist", "L_Hand", "R_Hand"]
        if sorted(names) != sorted(order):
            errors.append(f"bone names {names}")
        else:
            for f in range(frames):
                scene.frame_set(keyed[0] + f)
                for j, name in enumerate(order):
                    p = arm.matrix_world @ bones[name].head
                    d = float(np.linalg.norm(np.array(p) - want[f, j]))
                    if d > worst[0]:
                        worst = (d, (f, name))
            print(f"largest joint position difference {worst[0] * 1000:.4f} mm (frame, joint: {worst[1]})")
            if worst[0] > 1e-3:
                errors.append(f"joint positions differ by {worst[0] * 1000:.3f} mm > 1 mm at {worst[1]}")
    if errors:
        raise SystemExit("BVH check FAILED: " + "; ".join(errors))
    print("BVH check passed")


main()
