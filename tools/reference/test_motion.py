"""Tests of the synthetic motion generator (motion.py) and the training (train.py).

    /usr/bin/python3 -m unittest tools/reference/test_motion.py
"""
import argparse
import json
import sys
import tempfile
import unittest
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import model as M  # noqa: E402
import motion  # noqa: E402
import safetensors_io  # noqa: E402
import train  # noqa: E402


class Generator(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.seq = motion.generate(5, 30)
        cls.mounted = motion.generate(6, 20, mounting=True)

    def test_bone_lengths_constant(self):
        for s in (self.seq, self.mounted):
            p = s["p"]
            for j in range(1, 24):
                length = np.linalg.norm(p[:, j] - p[:, motion.PARENTS[j]], axis=-1)
                np.testing.assert_allclose(length, np.linalg.norm(s["offsets"][j]), atol=1e-9, err_msg=f"joint {j}")

    def test_subjects_differ_within_ten_percent(self):
        a, b = motion.generate(7, 20)["offsets"], motion.generate(8, 20)["offsets"]
        ratio = np.linalg.norm(a[1:], axis=1) / np.linalg.norm(motion.OFFSETS[1:], axis=1)
        self.assertTrue(np.all((ratio > 0.9 * 0.97 - 1e-12) & (ratio < 1.1 * 1.03 + 1e-12)))
        self.assertFalse(np.allclose(a, b))

    def test_orientations_orthonormal(self):
        for s in (self.seq, self.mounted):
            R = s["imu_raw"][..., 3:].reshape(-1, 3, 3).astype(np.float64)
            np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
            np.testing.assert_allclose(np.linalg.det(R), 1, atol=1e-12)
            r6 = s["rot6d"]
            np.testing.assert_allclose(np.linalg.norm(r6[..., :3], axis=-1), 1, atol=1e-12)
            np.testing.assert_allclose(np.linalg.norm(r6[..., 3:], axis=-1), 1, atol=1e-12)
            np.testing.assert_allclose((r6[..., :3] * r6[..., 3:]).sum(-1), 0, atol=1e-12)

    def test_second_difference_matches_analytic_derivative(self):
        # p(t) = A sin(wt) + c t²: p'' = −A w² sin(wt) + 2c. The central difference over ±n
        # frames (step h = n/60) is exact on t² and scales sin by (2 − 2cos(wh))/h², so its
        # error is within A w⁴ h²/12 of the analytic value.
        A, w, c = 0.3, 2 * np.pi * 1.7, 0.4
        t = np.arange(200) / motion.FPS
        p = (A * np.sin(w * t) + c * t * t)[:, None]
        got = motion.second_difference(p)[:, 0]
        tt = t[motion.ACC_N:-motion.ACC_N]
        want = -A * w * w * np.sin(w * tt) + 2 * c
        h = motion.ACC_N / motion.FPS
        bound = A * w ** 4 * h * h / 12
        self.assertLess(np.abs(got - want).max(), bound)
        self.assertGreater(np.abs(got - want).max(), bound / 10)   # the bound is tight, not vacuous

    def test_synthesized_acceleration_of_a_spinning_body(self):
        # The whole body in its rest pose spins about the up axis y at rate w while its
        # root moves as c(t) = (v t, 0, A sin(u t)): sensor s at r_s (rest, relative to the
        # root) has acceleration c'' − w² (Ry(wt) r_s)_xz, analytically. synthesize() must
        # give it for every frame 0…L−1 from the frames −n…L+n−1 it is passed.
        n, L, w, v, A, u = motion.ACC_N, 90, 1.3, 0.8, 0.2, 3.0
        t = (np.arange(L + 2 * n) - n) / motion.FPS
        Ry = motion.rot_axis(1, w * t)
        _, p_rest = motion.forward_kinematics(np.tile(np.eye(3), (1, 24, 1, 1)), motion.OFFSETS, np.zeros((1, 3)))
        c = np.stack([v * t, 0 * t, A * np.sin(u * t)], -1)
        R = np.repeat(Ry[:, None], 24, 1)
        p = c[:, None] + (Ry[:, None] @ p_rest[0][None, :, :, None])[..., 0]
        s = motion.synthesize(R, p, np.zeros(L, dtype=np.int32), [("stand still", 0, L)], motion.OFFSETS,
                              np.random.default_rng(0), False, 0.0, 0.0)
        r = p_rest[0, motion.SENSOR_BONE] + motion.SENSOR_POINT            # [6,3]
        tt = t[n:n + L]
        rot = (motion.rot_axis(1, w * tt)[:, None] @ r[None, :, :, None])[..., 0]
        want = -w * w * rot * np.array([1, 0, 1])
        want[..., 2] += -A * u * u * np.sin(u * tt)[:, None]
        h = n / motion.FPS
        bound = max(w, u) ** 4 * h * h / 12 * (np.linalg.norm(r, axis=-1).max() + A)
        self.assertLess(np.abs(s["imu_raw"][..., :3] - want).max(), bound)
        # Orientation: every bone's rotation, so the device reading is Ry(wt).
        np.testing.assert_allclose(s["imu_raw"][:, 2, 3:].reshape(L, 3, 3), motion.rot_axis(1, w * tt), atol=1e-12)

    def test_right_handed_body_in_w(self):
        # SPEC §7: left × up = forward. On every frame, (left hip − right hip) × (neck −
        # pelvis) must point to the toes' side (ankle → foot, both feet): a body whose
        # offsets were read with two axes swapped is mirrored and gives the opposite sign.
        for s in (self.seq, self.mounted, motion.generate(11, 60)):
            p = s["p"]
            side = np.cross(p[:, 1] - p[:, 2], p[:, 12] - p[:, 0])
            toes = p[:, 10] - p[:, 7] + p[:, 11] - p[:, 8]
            cos = (side * toes).sum(-1) / np.linalg.norm(side, axis=-1) / np.linalg.norm(toes, axis=-1)
            self.assertGreater(cos.min(), 0.1, f"frame {int(np.argmin(cos))}: the body is mirrored")
        # The T-pose of W: left at +x, up +y, toes +z, and the floor at y = 0.
        t = self.mounted["p"][0]
        self.assertGreater(t[1, 0] - t[2, 0], 0.1)
        self.assertGreater(t[12, 1] - t[0, 1], 0.3)
        self.assertGreater(t[10, 2] - t[7, 2], 0.05)
        self.assertAlmostEqual(float(t[[7, 8, 10, 11], 1].min()), 0.0, delta=0.02)

    def test_labels_cover_their_spans(self):
        for s in (self.seq, self.mounted):
            L = len(s["kind"])
            frame = [lb for lb in s["labels"] if lb["group"] == 1]
            self.assertEqual(frame[0]["start"], 0)
            self.assertEqual(frame[-1]["end"], L)
            for a, b in zip(frame, frame[1:]):
                self.assertEqual(a["end"], b["start"])     # contiguous, no gaps, no overlaps
            for lb in frame:
                kinds = set(s["kind"][lb["start"]:lb["end"]].tolist())
                self.assertEqual(kinds, {motion.K[lb["text"]]}, lb)
            seq = [lb for lb in s["labels"] if lb["group"] == 0]
            self.assertEqual(len(seq), 1)
            counts = np.bincount(s["kind"], minlength=len(motion.KINDS))
            self.assertEqual(counts[motion.K[seq[0]["text"]]], counts.max())

    def test_kinds_and_sitting_order(self):
        texts = [lb["text"] for lb in motion.generate(9, 60)["labels"] if lb["group"] == 1]
        for a, b in zip(texts, texts[1:]):
            if a == "sit down":
                self.assertEqual(b, "sit still")
            if a == "sit still":
                self.assertEqual(b, "stand up")
            if b in ("sit still", "stand up"):
                self.assertIn(a, ("sit down", "sit still"))
        seen = set()
        for seed in range(10, 20):
            seen |= set(motion.generate(seed, 40)["kind"].tolist())
        self.assertGreaterEqual(len(seen), 12)

    def test_truth_follows_spec7(self):
        s = self.seq
        R, p = s["R"], s["p"]
        L = len(s["kind"])
        RrT = np.swapaxes(R[:, 0], -1, -2)
        # positions: R_rootᵀ (p_j − p_root); rotations: first two columns of R_rootᵀ R_j
        j = motion.JOINTS.index(18)
        np.testing.assert_allclose(s["pos"][:, j], np.einsum("tij,tj->ti", RrT, p[:, 18] - p[:, 0]), atol=1e-12)
        Rj = RrT @ R[:, 18]
        np.testing.assert_allclose(s["rot6d"][:, j], np.concatenate([Rj[:, :, 0], Rj[:, :, 1]], -1), atol=1e-12)
        # root velocity integrates the pelvis path: p(t+1) = p(t) + R_root(t) v / 60
        step = np.einsum("tij,tj->ti", R[:-1, 0], s["root_vel"][:-1]) / motion.FPS
        np.testing.assert_allclose(p[:-1, 0] + step, p[1:, 0], atol=1e-12)
        self.assertEqual(s["rot6d"].shape, (L, 15, 6))

    def test_mounting_starts_with_a_tpose(self):
        s = self.mounted
        np.testing.assert_allclose(s["R"][:motion.FPS], np.broadcast_to(np.eye(3), (motion.FPS, 24, 3, 3)),
                                   atol=1e-12)
        self.assertTrue(np.all(s["kind"][:motion.FPS] == motion.K["t-pose"]))
        dev = s["imu_raw"][:motion.FPS, :, 3:].reshape(-1, 6, 3, 3)
        np.testing.assert_allclose(dev, np.broadcast_to(np.swapaxes(s["mount"], -1, -2), dev.shape), atol=1e-12)
        np.testing.assert_allclose(s["imu_raw"][:motion.FPS - motion.ACC_N, :, :3], 0, atol=1e-9)   # still
        # Every sensor's mounting differs from the identity (the calibration has work to do).
        self.assertTrue(all(np.abs(m - np.eye(3)).max() > 0.1 for m in s["mount"]))

    def test_noise_levels(self):
        clean, noisy = motion.generate(11, 20), motion.generate(11, 20, acc_noise=0.5, rot_noise=2.0)
        d = noisy["imu_raw"][..., :3] - clean["imu_raw"][..., :3]
        self.assertAlmostEqual(float(d.std()), 0.5, delta=0.02)
        Rc = clean["imu_raw"][..., 3:].reshape(-1, 3, 3)
        Rn = noisy["imu_raw"][..., 3:].reshape(-1, 3, 3)
        ang = np.arccos(np.clip((np.trace(np.swapaxes(Rc, -1, -2) @ Rn, axis1=-2, axis2=-1) - 1) / 2, -1, 1))
        # the angle of N(0, σ²) per axis is Maxwell distributed: mean 2σ·sqrt(2/π)
        self.assertAlmostEqual(float(ang.mean()), 2 * 2.0 * motion.DEG * np.sqrt(2 / np.pi), delta=0.002)

    def test_cli_writes_the_interface_files(self):
        with tempfile.TemporaryDirectory() as d:
            motion.main(["--seed", "3", "--seconds", "20", "--mounting", "--out", d])
            imu, _ = safetensors_io.load(f"{d}/imu.safetensors")
            truth, meta = safetensors_io.load(f"{d}/truth.safetensors")
            labels = json.loads(Path(f"{d}/labels.json").read_text())
        self.assertEqual(tuple(imu["imu_raw"].shape), (1200, 6, 12))
        self.assertEqual(imu["imu_raw"].dtype, torch.float32)
        self.assertEqual({k: tuple(v.shape) for k, v in truth.items()},
                         {"rot6d": (1200, 15, 6), "pos": (1200, 15, 3), "root_vel": (1200, 3), "kind": (1200,),
                          "root_rotmat": (1200, 3, 3), "root_pos": (1200, 3), "offsets": (24, 3)})
        self.assertEqual(truth["kind"].dtype, torch.int32)
        self.assertEqual(json.loads(meta["imutext.kinds"]), motion.KINDS)
        self.assertEqual(labels[0], {"text": "t-pose", "group": 1, "start": 0, "end": 60})


class Training(unittest.TestCase):
    def test_batched_forward_equals_one_window_at_a_time(self):
        cfg = M.make_config("tiny", "offline")
        m = train.init_model(cfg, 3).eval()
        g = torch.Generator().manual_seed(0)
        B, T, N, w = 3, cfg["frames"], 4, cfg["text"]["width"]
        imu = M.normalize_imu(torch.randn(B * T, 6, 12, generator=g), 30).reshape(B, T, 6, 12)
        imu[..., 3:] = torch.linalg.qr(torch.randn(B, T, 6, 3, 3, generator=g))[0].reshape(B, T, 6, 9)
        clip = torch.randn(B, N, w, generator=g)
        group = torch.randint(2, (B, N), generator=g, dtype=torch.int32)
        tm = torch.rand(B, N, generator=g) * T
        valid = torch.tensor([[1, 1, 1, 1], [1, 1, 0, 0], [1, 0, 0, 0]], dtype=torch.bool)
        with torch.no_grad():
            out, trace = m(imu, None, group, tm, valid, clip_features=clip, smooth_out=False)
            for b in range(B):
                k = int(valid[b].sum())
                o1, t1 = m(imu[b], None, group[b, :k], tm[b, :k], clip_features=clip[b, :k])
                torch.testing.assert_close(trace["head.out"][b], t1["head.out"], atol=2e-5, rtol=1e-4)
                torch.testing.assert_close(out["sim"][b], o1["sim"], atol=2e-6, rtol=1e-5)
                torch.testing.assert_close(out["sigma"][b], o1["sigma"])

    def test_sigma_loss_on_a_hand_computed_case(self):
        # One window, online tiny: put the head output and σ where we know them and
        # compare every loss term with its formula evaluated by hand.
        cfg = M.make_config("tiny", "online")
        m = train.init_model(cfg, 1).eval()
        T, J = cfg["frames"], 15
        with torch.no_grad():
            m.head.fc2.weight.zero_()
            m.head.fc2.bias.fill_(0.5)          # y = 0.5 in every channel, every frame
            m.sensor.unc.fc2.weight.zero_()
            m.sensor.unc.fc2.bias.fill_(0.0)    # σ = softplus(0) + 1e-4 = ln 2 + 1e-4
        y = torch.zeros(1, T, 9 * J + 3)
        y[..., :6 * J] = 1.0                    # rot error 0.5 in 90 channels
        res = train.losses(m, cfg, {"imu": torch.zeros(1, T, 6, 12), "y": y}, resample=False)
        dq, dp, ds = 90 * 0.25, 45 * 0.25, 3 * 0.25
        u = 12 * (np.log(2) + 1e-4)
        S = 6 * u
        self.assertAlmostEqual(float(res["recon"]), dq + 10 * dp + ds, places=4)
        self.assertAlmostEqual(float(res["sigma"]), 0.1 * (dq / S ** 2 + dp / S ** 2 + 6 * u * u), places=4)

    def test_contrastive_loss_on_a_hand_computed_case(self):
        cfg = M.make_config("tiny", "offline")
        m = train.init_model(cfg, 2).eval()
        g = torch.Generator().manual_seed(1)
        T, w = cfg["frames"], cfg["text"]["width"]
        bt = {"imu": torch.zeros(2, T, 6, 12), "y": torch.zeros(2, T, 138),
              "clip": torch.randn(2, 1, w, generator=g), "group": torch.ones(2, 1, dtype=torch.int32),
              "time": torch.full((2, 1), 40.0), "valid": torch.ones(2, 1, dtype=torch.bool)}
        bt["imu"][..., 3:] = torch.eye(3).flatten()
        bt["imu"][1, :, 2, 0] = 0.5              # the two windows differ
        log_tau = torch.tensor(np.log(0.1))
        res = train.losses(m, cfg, bt, log_tau, resample=False)
        with torch.no_grad():
            s = [[0.0, 0.0], [0.0, 0.0]]
            outs = [m(bt["imu"][i], None, bt["group"][i], bt["time"][i], clip_features=bt["clip"][i])[1]
                    for i in range(2)]
            for i in range(2):
                for j in range(2):
                    a, b = outs[i]["htt.cls.out"], outs[j]["text.out"][0]
                    s[i][j] = float(a @ b / (a.norm() * b.norm())) / 0.1
        h1 = sum(s[i][i] - np.log(np.exp(s[i][0]) + np.exp(s[i][1])) for i in range(2))
        h2 = sum(s[i][i] - np.log(np.exp(s[0][i]) + np.exp(s[1][i])) for i in range(2))
        self.assertAlmostEqual(float(res["contrastive"]), -0.01 / 4 * (h1 + h2), places=5)

    def test_temporal_loss_on_a_hand_computed_case(self):
        # One stream pair: the first window's error 0, the second's a constant c on one
        # position channel. Within each window every difference is 0; the stitched run
        # streaming shows (2h frames of the first, h of the second) steps by c once: its
        # second differences are c, −c (of 3h − 2) and third ones c, −2c, c (of 3h − 3),
        # each weighted by β.
        cfg = M.make_config("tiny", "online")
        T, h, c = cfg["frames"], cfg["stream_hop"], 0.01
        err = torch.zeros(2, T, 138, dtype=torch.float64)
        err[1, :, 90] = c
        want = 10 * c * c * (2 / (3 * h - 2) + 6 / (3 * h - 3))
        self.assertAlmostEqual(float(train.temporal_loss(cfg, err)), want, places=12)
        self.assertAlmostEqual(float(train.temporal_loss(cfg, err, rot=0.1)), want, places=12)  # a position channel
        err[1, :, 0] = c                        # and a rotation channel, weighted λ·rot
        self.assertAlmostEqual(float(train.temporal_loss(cfg, err, rot=0.1)), want * 1.01, places=12)
        # A window whose error is linear in time has no second difference anywhere.
        err = torch.zeros(2, T, 138, dtype=torch.float64)
        err[0, :, 0] = torch.arange(T) * c
        err[1, :, 0] = (torch.arange(T) + h) * c
        self.assertAlmostEqual(float(train.temporal_loss(cfg, err)), 0.0, places=12)

    def test_text_hinge_on_a_hand_computed_case(self):
        # Offline pairs (labels, none): the hinge counts only pairs whose labelled window is
        # worse, by e_labels − e_none, averaged over the labelled pairs.
        cfg = M.make_config("tiny", "offline")
        m = train.init_model(cfg, 2).eval()
        T, w = cfg["frames"], cfg["text"]["width"]
        g = torch.Generator().manual_seed(3)
        imu = torch.zeros(4, T, 6, 12)
        imu[..., 3:] = torch.eye(3).flatten()
        imu[2:, :, 1, 0] = 0.3
        bt = {"imu": imu, "y": torch.zeros(4, T, 138), "clip": torch.randn(4, 1, w, generator=g),
              "group": torch.ones(4, 1, dtype=torch.int32), "time": torch.full((4, 1), 40.0),
              "valid": torch.tensor([[True], [False], [True], [False]]), "pairs": True}
        res = train.losses(m, cfg, bt, torch.tensor(np.log(0.1)), resample=False, text_hinge=2.0)
        with torch.no_grad():
            e = []
            for i in range(4):
                k = 1 if bool(bt["valid"][i, 0]) else 0
                _, t = m(imu[i], None, bt["group"][i, :k], bt["time"][i, :k], clip_features=bt["clip"][i, :k],
                         smooth_out=False)
                y = t["head.out"]
                e.append(float(((y[:, :90] ** 2).sum(-1) + 10 * (y[:, 90:135] ** 2).sum(-1)).mean()))
        want = 2.0 * (max(0.0, e[0] - e[1]) + max(0.0, e[2] - e[3])) / 2
        self.assertAlmostEqual(float(res["text_hinge"]), want, places=4)
        self.assertNotEqual(e[0], e[1])     # the labels change the output: the case tests something

    def test_tiny_training_loss_drops(self):
        # A few dozen steps of the tiny offline model, starting from the mean pose (the
        # head's bias): the total loss drops. (Beating the mean pose takes more steps than
        # CI should spend: 60 steps give 2.38 against the mean pose's 2.31; the trained
        # models' README numbers are that check.)
        cfg = train.make_config("tiny", "offline")
        data = train.load_data(cfg, 2000, 2, np.random.default_rng(0))
        y_all = torch.cat([d[1] for d in data])
        model = train.init_model(cfg, 4, y_all.mean(0))
        bank = (torch.randn(len(motion.KINDS), cfg["text"]["width"], generator=torch.Generator().manual_seed(0)),
                {k: i for i, k in enumerate(motion.KINDS)})
        log_tau = torch.nn.Parameter(torch.tensor(np.log(0.07), dtype=torch.float32))
        params = [p for p in model.parameters() if p.requires_grad] + [log_tau]
        a = argparse.Namespace(steps=60, minutes=1, lr=1e-3, batch=8, label_dropout=0.2, log_every=1000,
                               temporal=10.0, text_hinge=1.0, resample="frame",
                               temporal_from=0.15, temporal_full=0.4, temporal_rot=1.0)
        hist = train.fit(model, cfg, data, params, a, torch.Generator().manual_seed(0), bank, log_tau)
        self.assertEqual(len(hist), 60)
        self.assertLess(np.mean(hist[-10:]), 0.8 * np.mean(hist[:5]), hist)


if __name__ == "__main__":
    unittest.main()
