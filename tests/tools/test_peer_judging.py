"""ctest `peer_judging`: how bench/peers/run.py judges a row's outputs (its max rel. error
column and **WRONG** flag), on hand-made rows.

- float32 rows: the largest error of every output against SPEC §9's 1e-3.
- bf16 rows: rotmat* left out, the rest against SPEC §10's 3e-2.
- int8 rows: rotmat* and the offline sim left out (run.py says why: on random weights the
  int8 reference scatters sim more than its own distance from float32); imutext-int8 at
  5e-2, onnxruntime-int8 at 0.3 (a broken rewrite gives O(1) errors); the sim's error is
  still printed in the cell.
"""
import importlib.util
import sys
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("peer_run", ROOT / "bench" / "peers" / "run.py")
run = importlib.util.module_from_spec(spec)
sys.modules["peer_run"] = run
spec.loader.exec_module(run)


def row(engine, errs, threads=1, case="offline"):
    return {"engine": engine, "threads": threads, "case": case, "rel_err": errs, "max_rel_err": max(errs.values()),
            "median_ms": 1.0, "p10_ms": 0.9, "p90_ms": 1.1, "speedup_vs_best_peer": None, "runs": 3}


def cell(r):
    """The max rel. error cell of r's line in run.py's markdown."""
    lines = run.markdown([r], {}, []).splitlines()
    line = next(l for l in lines if l.startswith(f"| {r['engine']} ") or l.startswith(f"| **{r['engine']}** "))
    return line.split("|")[-2].strip()


class Judging(unittest.TestCase):
    def test_float32_counts_every_output(self):
        r = row("imutext", {"head_out": 1e-5, "rotmat": 2e-3, "sigma": 1e-6})
        self.assertEqual(run.judged_err(r), (2e-3, 1e-3))
        self.assertIn("**WRONG**", cell(r))

    def test_bf16_leaves_rotmat_out(self):
        r = row("imutext-bf16", {"head_out": 5.9e-3, "rotmat": 0.4, "sigma": 1e-4})
        self.assertEqual(run.judged_err(r), (5.9e-3, 3e-2))
        self.assertNotIn("WRONG", cell(r))

    def test_int8_leaves_rotmat_and_sim_out_and_shows_sim(self):
        r = row("imutext-int8", {"head_out": 1.7e-2, "rotmat": 0.31, "sigma": 3.7e-4, "sim": 0.19})
        self.assertEqual(run.judged_err(r), (1.7e-2, 5e-2))
        c = cell(r)
        self.assertNotIn("WRONG", c)
        self.assertIn("sim 1.9e-01", c)

    def test_int8_head_out_past_its_tolerance_is_wrong(self):
        r = row("imutext-int8", {"head_out": 6e-2, "rotmat": 0.3, "sigma": 3e-4}, case="online")
        self.assertEqual(run.judged_err(r)[0], 6e-2)
        c = cell(r)
        self.assertIn("**WRONG**", c)
        self.assertNotIn("sim", c)

    def test_onnxruntime_int8_has_the_looser_bound(self):
        ok = row("onnxruntime-int8", {"head_out": 0.2, "rotmat": 0.5, "sigma": 4e-4, "sim": 0.9})
        self.assertEqual(run.judged_err(ok), (0.2, 0.3))
        bad = row("onnxruntime-int8", {"head_out": 0.31, "rotmat": 0.5, "sigma": 4e-4})
        self.assertGreater(*run.judged_err(bad))


if __name__ == "__main__":
    unittest.main()
