"""Unit tests of sequence.py: SPEC §5 label selection and the §8 offline window layout
(the same cases as tests/model/drivers/test_sequence.cpp SelectLabelsRules), and labels from a bank."""
import sys
import unittest
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import model as M  # noqa: E402
import sequence as S  # noqa: E402
import synth  # noqa: E402

WEIGHTS = Path(__file__).resolve().parents[2] / "weights"

CFG = {"frames": 80, "seq_label_threshold": 15, "max_labels": 32}


def lab(text, group, s=None, e=None):
    d = {"text": text, "group": group}
    if s is not None:
        d.update(start=s, end=e)
    return d


class SelectLabels(unittest.TestCase):
    def test_frame_labels_sorted_merged(self):
        ls = [lab("b", 1, 30, 50), lab("a", 1, 10, 20), lab("a", 1, 15, 40), lab("c", 1, 90, 100),
              lab("a", 1, 60, 70), lab("s", 0)]
        self.assertEqual(S.select_labels(CFG, ls, 200, 0),
                         [(1, 1, 25.0), (0, 1, 40.0), (4, 1, 65.0), (5, 0, 40.0)])
        self.assertEqual(S.select_labels(CFG, ls, 200, 120), [(5, 0, 40.0)])

    def test_many_sequence_labels(self):
        seq = [lab(f"s{i}", 0, i * 3, 80 - i % 4) for i in range(16)]
        self.assertEqual([s[0] for s in S.select_labels(CFG, seq, 80, 0)], [0, 1, 2, 3, 4, 5])
        self.assertEqual(len(S.select_labels(CFG, seq[:14], 80, 0)), 14)

    def test_max_labels(self):
        cfg = dict(CFG, max_labels=3)
        many = [lab("s", 0), lab("x", 1, 0, 5), lab("y", 1, 1, 5), lab("z", 1, 2, 5)]
        self.assertEqual([s[0] for s in S.select_labels(cfg, many, 80, 0)], [1, 2, 3])

    def test_spans_and_windows(self):
        self.assertEqual(S.span_frames(0.5, 1.0), (30, 60))
        kept = S.normalise_labels([lab("x", 1, 5, 5), lab("y", 0), {"text": "z", "group": 1,
                                                                   "start_s": 1.0, "end_s": 1.005}])
        self.assertEqual([k["text"] for k in kept], ["y"])
        self.assertEqual(S.window_starts(37, 80), [0])
        self.assertEqual(S.window_starts(160, 80), [0, 80])
        self.assertEqual(S.window_starts(167, 80), [0, 80, 87])


class BankLabels(unittest.TestCase):
    def test_bank_features_give_what_the_tower_gives(self):
        # A bank made of the tower's own features: the driver's outputs are the same,
        # and a bank row is used as it is (a changed row changes the outputs).
        model, _ = M.load_model(WEIGHTS / "tiny_offline_stress.safetensors")
        cfg = model.cfg
        labels = S.normalise_labels([lab("walk", 1, 0, 50), lab("wave", 1, 40, 90), lab("tired", 0)])
        tokens = torch.stack([S.text_tokens(cfg, l["text"]) for l in labels])
        with torch.no_grad():
            feats = model.text.clip(tokens)
        bank = ({"tired": 0, "walk": 1, "wave": 2}, feats[[2, 0, 1]])
        imu_raw = synth.generate(100, 3)
        tower, _ = S.run_sequence(model, imu_raw, labels, tokens)
        banked, _ = S.run_sequence(model, imu_raw, labels, tokens, S.label_features(model, labels, tokens, bank))
        for k in ("head.out", "head.out_smoothed", "sim", "sigma"):
            self.assertTrue(torch.equal(tower[k], banked[k]), k)
        bank[1][0] += 1.0
        moved, _ = S.run_sequence(model, imu_raw, labels, tokens, S.label_features(model, labels, tokens, bank))
        self.assertFalse(torch.equal(tower["head.out"], moved["head.out"]))

    def test_bank_only_file(self):
        w = WEIGHTS / "trained_offline.safetensors"
        with self.assertRaisesRegex(ValueError, "missing"):
            M.load_model(w)                  # no text.clip.*: needs a bank
        model, _ = M.load_model(w, need_clip=False)
        self.assertFalse(model.has_clip)
        bank = S.read_bank(WEIGHTS / "trained_offline.bank.safetensors")
        labels = S.normalise_labels([lab("sit still", 1, 0, 40), lab("walk", 0)])
        tokens = torch.zeros(2, model.cfg["text"]["context"], dtype=torch.int32)
        f = S.label_features(model, labels, tokens, bank)
        self.assertTrue(torch.equal(f[0], bank[1][bank[0]["sit still"]]))
        self.assertTrue(torch.equal(f[1], bank[1][bank[0]["walk"]]))
        with self.assertRaisesRegex(ValueError, "'moonwalk' is not in"):
            S.label_features(model, labels + [lab("moonwalk", 0)], torch.zeros(3, 77, dtype=torch.int32), bank)


if __name__ == "__main__":
    unittest.main()
