"""Tests of pictures.py's animation (--anim-gif): the GIF's frames and timing, the drawn
bones are the exported joints, the body upright and not mirrored, the per-frame label.
No CLI, no network; ~3 s.

    /usr/bin/python3 -m unittest tools/reference/test_pictures.py
"""
import json
import sys
import tempfile
import unittest
from pathlib import Path

import numpy as np
import torch
from mpl_toolkits.mplot3d import proj3d
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parent))
import motion  # noqa: E402
import pictures  # noqa: E402
import safetensors_io  # noqa: E402


def write_joints(path, joints):
    safetensors_io.save(str(path), {"joints": torch.from_numpy(np.ascontiguousarray(joints, dtype=np.float32))},
                        {"imutext.format": "1"})


def tpose(root=(0.0, 0.95, 0.0)):
    """SMPL's rest T-pose in W (identity rotations): faces +z, left at +x."""
    local = np.tile(np.eye(3), (1, 24, 1, 1))
    return motion.forward_kinematics(local, motion.OFFSETS, np.array([root]))[1]   # [1,24,3]


def screen(ax, w):
    """Display coordinates (pixels) of the W point w as drawn in ax."""
    m = pictures.world_to_mpl(np.asarray(w, dtype=np.float64))
    x, y, _ = proj3d.proj_transform(m[0], m[1], m[2], ax.get_proj())
    return ax.transData.transform((x, y))


class Animation(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        d = Path(cls.tmp.name)
        cls.seq = motion.generate(3, 2)                       # 120 frames
        motion.write(cls.seq, d / "seq", {"seed": 3, "seconds": 2})
        cls.truth = cls.seq["p"]
        rng = np.random.default_rng(0)
        cls.pred = cls.truth + rng.normal(0, 0.02, cls.truth.shape)
        write_joints(d / "truth.smpl.safetensors", cls.truth)
        write_joints(d / "pred.smpl.safetensors", cls.pred)
        cls.d = d

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def run_main(self, gif, frames="10:70", fps=20):
        pictures.main(["--seq", str(self.d / "seq"), "--anim-truth", str(self.d / "truth.smpl.safetensors"),
                       "--anim-pred", f"model={self.d / 'pred.smpl.safetensors'}", "--anim-frames", frames,
                       "--anim-fps", str(fps), "--anim-dpi", "30", "--anim-gif", str(gif)])

    def test_gif_frames_timing_and_determinism(self):
        a, b = self.d / "a.gif", self.d / "b.gif"
        self.run_main(a)
        self.run_main(b)
        self.assertEqual(a.read_bytes(), b.read_bytes())      # same inputs, same GIF
        with Image.open(a) as im:
            self.assertEqual(im.n_frames, 20)                 # frames 10, 13, ..., 67: 60 frames at 60/20
            total = 0
            for i in range(im.n_frames):
                im.seek(i)
                total += im.info["duration"]
            self.assertEqual(total, 1000)                     # 60 frames of 60 Hz: real time
            self.assertEqual(im.size, (int(2.7 * 2 * 30), int(3.0 * 30)))

    def test_drawn_bones_are_the_joints(self):
        frames = [10, 40, 99]
        for root in ("own", "truth"):
            fig, update, lines = pictures.make_animation(
                [("truth", self.truth), ("model", self.pred)], ["x"] * 120, frames, root=root)
            for i, f in enumerate(frames):
                update(i)
                for b, J in enumerate((self.truth, self.pred)):
                    if root == "truth":
                        J = J - J[:, :1] + self.truth[:, :1]
                    for j in range(1, 24):
                        x, y, z = lines[b][j - 1].get_data_3d()
                        want = pictures.world_to_mpl(J[f, [motion.PARENTS[j], j]])
                        np.testing.assert_allclose(np.stack([x, y, z], 1), want, atol=1e-12,
                                                   err_msg=f"root {root} frame {f} body {b} joint {j}")
            pictures.plt.close(fig)

    def test_upright_and_not_mirrored(self):
        self.assertAlmostEqual(np.linalg.det(pictures.world_to_mpl(np.eye(3))), 1.0)   # a rotation
        J = tpose()
        for azim, left_on_right in ((0.0, True), (180.0, False), (35.0, True)):
            # azim 0: the viewer in front (+z) of the body facing +z sees its left (+x) on
            # the right, as one sees a person facing one; from behind (180) on the left.
            fig, update, _ = pictures.make_animation([("truth", J)], ["t-pose"], [0], azim=azim)
            update(0)
            fig.canvas.draw()
            ax = fig.axes[0]
            lhand, rhand, head, pelvis = (screen(ax, J[0, k]) for k in (22, 23, 15, 0))
            lfoot = screen(ax, J[0, 10])
            self.assertEqual(lhand[0] > rhand[0], left_on_right, f"azim {azim}")
            self.assertGreater(head[1], pelvis[1] + 20)       # up is up on screen
            self.assertGreater(pelvis[1], lfoot[1] + 20)
            pictures.plt.close(fig)

    def test_labels_from_labels_json_else_kinds(self):
        d = self.d / "seq"
        kinds = json.loads(safetensors_io.load(str(d / "truth.safetensors"))[1]["imutext.kinds"])
        names = pictures.frame_labels(d, 120)
        self.assertEqual(names, [motion.KINDS[k] for k in self.seq["kind"]])   # the generator's spans
        self.assertEqual(kinds, motion.KINDS)
        other = self.d / "seq2"
        other.mkdir()
        (other / "truth.safetensors").write_bytes((d / "truth.safetensors").read_bytes())
        (other / "labels.json").write_text(json.dumps([{"text": "wave", "group": 1, "start": 5, "end": 10},
                                                       {"text": "nod", "group": 1, "start_s": 0.1, "end_s": 0.2},
                                                       {"text": "seq", "group": 0}]))
        names = pictures.frame_labels(other, 120)
        self.assertEqual(names[5], "wave")
        self.assertEqual(names[6], "wave / nod")
        self.assertEqual(names[11], "nod")                  # 0.1 s..0.2 s: frames 6..11
        self.assertEqual(names[12], motion.KINDS[self.seq["kind"][12]])
        self.assertEqual(names[4], motion.KINDS[self.seq["kind"][4]])
        self.assertEqual(names[50], motion.KINDS[self.seq["kind"][50]])


if __name__ == "__main__":
    unittest.main()
