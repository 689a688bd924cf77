"""Side-by-side benchmark: imutext vs PyTorch (eager, TorchScript) vs ONNX Runtime on the
same exported model and the same input window, in one run (run with /usr/bin/python3;
bench/peers/run.sh prepares everything and calls this).

Each (engine, threads) is a persistent child process speaking a line protocol on
stdin/stdout ("run" -> one inference, prints its in-process elapsed ms; "out PREFIX" ->
writes the outputs). The driver interleaves the children of a case round-robin
(every round all engines once, in a fresh seeded random order), waits --gap-ms between
two requests so that no engine's idle thread pool still spins while the next one runs,
and takes median / p10 / p90 of the timed runs after warm-up. Every engine's outputs are
then compared with PyTorch eager at 1 thread: max|a-b| / max|ref| per output tensor
(head output, rotmat, sigma, sim), the largest reported.

Peer children run with OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE removed from their
environment (only theirs), OMP_NUM_THREADS / OPENBLAS_NUM_THREADS = threads, and the
PyTorch children with an OpenBLAS build on LD_LIBRARY_PATH (--openblas-dir).
"""
import argparse
import datetime
import json
import os
import platform
import random
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
OUT = HERE / "out"
CASE_TITLES = {"online": "base online window (80 frames)",
               "offline": "base offline window, 8 bank labels",
               "clip": "frozen CLIP tower on 8 labels × 77 tokens"}
CASE_NOTES = {"clip": "PyTorch eager / TorchScript / ONNX run all 77 positions of the 8 labels "
              "as one batch under the causal mask (as CLIP does) and take each label's "
              "first-EOT feature; imutext's `ClipTower` computes only the positions up to each "
              "label's first EOT (the causal mask makes the later ones irrelevant to it), "
              "{rows}. Error = max|a−b| / max|ref| over the [8,512] features."}
# imutext-bf16: SPEC §10 bf16 (--precision bf16); its error is shown, and it is left out
# of the float32 speed-ups (TOL below). PyTorch's own CPU bf16 (torch.autocast("cpu",
# torch.bfloat16) around the eager model) does not run this model in PyTorch 1.13
# ("expected scalar type BFloat16 but found Float", measured 2026-12-16), so it has no row.
# onnxruntime-int8: the same ONNX model rewritten by quantize_dynamic.py into the graph
# onnxruntime's quantize_dynamic emits (DynamicQuantizeLinear uint8 per tensor +
# MatMulInteger, int8 weights per output channel, on the SPEC §11 Linears), run by the same
# ort_peer.js; its error is shown against eager and against the float32 ONNX model, and it
# is left out of the float32 speed-ups.
# imutext-int8: SPEC §11 (--precision int8), beside onnxruntime-int8; judged like the
# int8 goldens against float32 (1.5 × the int8 reference's own distance from float32,
# 2.6e-2–3.3e-2 on the base models: TOL_INT8), rotmat* exempt, and so is the offline
# model's sim (int8 rows only): on these random weights it is a cosine near 0 (|sim| =
# 0.03) that int8's rounding points scatter, the int8 PyTorch reference itself by 0.105
# relative between float32 and float64 (2026-12-24), more than 1.5× its own distance
# from float32 (0.048), so export.py writes no base offline int8 golden and no SPEC §11
# tolerance exists for it; its error is still shown.
ENGINES = ["imutext", "pytorch-eager", "torchscript", "onnxruntime", "onnxruntime-int8",
           "imutext-bf16", "imutext-int8"]
REF = ("pytorch-eager", 1)


def sh(cmd):
    try:
        return subprocess.run(cmd, shell=True, capture_output=True, text=True, timeout=60).stdout.strip()
    except Exception:  # noqa: BLE001
        return ""


class Child:
    def __init__(self, case, engine, threads, argv, env, cwd):
        self.case, self.engine, self.threads = case, engine, threads
        logdir = OUT / "logs"
        logdir.mkdir(parents=True, exist_ok=True)
        self.log = open(logdir / f"{case}.{engine}.t{threads}.stderr", "w")
        self.p = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=self.log, env=env, cwd=cwd, text=True, bufsize=1)
        self.ready = self._line()
        if not self.ready.startswith("ready"):
            raise RuntimeError(f"{engine} t{threads}: {self.ready or 'exited'} "
                               f"(see {self.log.name})")
        self.ms = []

    def _line(self):
        line = self.p.stdout.readline()
        return line.strip()

    def request(self, cmd):
        self.p.stdin.write(cmd + "\n")
        self.p.stdin.flush()
        line = self._line()
        if not line or line.startswith("error"):
            raise RuntimeError(f"{self.engine} t{self.threads}: {line or 'exited'}")
        return line

    def run(self):
        return float(self.request("run"))

    def close(self):
        try:
            self.p.stdin.write("quit\n")
            self.p.stdin.flush()
            self.p.wait(timeout=20)
        except Exception:  # noqa: BLE001
            self.p.kill()
        self.log.close()


def child_env(threads, openblas_dir, torch_child):
    env = dict(os.environ)
    # These two slow OpenBLAS on this CPU: removed for the peer children only.
    env.pop("OPENBLAS_CORETYPE", None)
    env.pop("OPENBLAS_L2_SIZE", None)
    env["OMP_NUM_THREADS"] = str(threads)
    env["OPENBLAS_NUM_THREADS"] = str(threads)
    if torch_child and openblas_dir:
        env["LD_LIBRARY_PATH"] = openblas_dir + (":" + env["LD_LIBRARY_PATH"]
                                                 if env.get("LD_LIBRARY_PATH") else "")
    return env


def start_children(case, threads_list, a, skipped):
    meta = json.loads((OUT / case / "meta.json").read_text())
    kids = []
    for engine in ENGINES:
        for n in threads_list:
            if engine == "imutext" and case == "clip":
                argv = [a.imutext_peer, "--weights", meta["weights"], "--tokens",
                        str(OUT / case / "tokens.i32"), "--threads", str(n),
                        "--labels", str(meta["n_labels"])]
            elif engine in ("imutext", "imutext-bf16", "imutext-int8"):
                if case == "clip":  # the tower's reduced precisions are not a peer case
                    continue
                argv = [a.imutext_peer, "--weights", meta["weights"], "--inputs", str(OUT / case),
                        "--threads", str(n), "--labels", str(meta.get("n_labels", 0)),
                        "--precision", {"imutext-bf16": "bf16", "imutext-int8": "int8"}.get(engine, "fp32")]
            elif engine in ("pytorch-eager", "torchscript"):
                argv = [sys.executable, str(HERE / "torch_peer.py"), "--engine",
                        "eager" if engine == "pytorch-eager" else "torchscript",
                        "--case", case, "--threads", str(n)]
            else:
                if not meta.get("onnx", {}).get("ok"):
                    skipped.append((case, engine, meta.get("onnx", {}).get("error", "no export")))
                    continue
                model = meta["onnx"]["path"]
                if engine == "onnxruntime-int8":
                    model = int8_model(model)
                    if not Path(model).exists():
                        if n == threads_list[0]:
                            skipped.append((case, engine, f"no {Path(model).name} "
                                            "(bench/peers/quantize_dynamic.py, run.sh makes it)"))
                        continue
                argv = ["node", str(HERE / "ort_peer.js"), "--model", model,
                        "--inputs", str(OUT / case), "--threads", str(n)]
            env = child_env(n, a.openblas_dir, engine in ("pytorch-eager", "torchscript"))
            try:
                kids.append(Child(case, engine, n, argv, env, str(HERE)))
                print(f"[run] {case}: {engine} t{n}: {kids[-1].ready}", flush=True)
            except Exception as e:  # noqa: BLE001
                skipped.append((case, f"{engine} t{n}", str(e)))
                print(f"[run] {case}: {engine} t{n} did not start: {e}", flush=True)
    return kids, meta


def int8_model(onnx_path):
    """out/<case>.onnx -> out/<case>.int8.onnx (quantize_dynamic.py's default output)."""
    p = Path(onnx_path)
    return str(p.with_name(p.name.removesuffix(".onnx") + ".int8.onnx"))


def read_outputs(prefix, names):
    out = {}
    for n in names:
        p = Path(f"{prefix}.{n}.f32")
        out[n] = np.fromfile(p, "<f4").astype(np.float64) if p.exists() else None
    return out


def rel_err(a, b):
    if a is None or a.shape != b.shape:
        return float("inf")
    if not np.all(np.isfinite(a)):
        return float("inf")
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-30))


def bench_case(case, a, skipped):
    kids, meta = start_children(case, a.threads, a, skipped)
    try:
        gap = a.gap_ms / 1e3
        t0 = time.time()
        rounds = a.warmup + a.runs
        order = random.Random(1234)
        for r in range(rounds):
            for kid in order.sample(kids, len(kids)):   # a fresh order every round
                time.sleep(gap)
                ms = kid.run()
                if r >= a.warmup:
                    kid.ms.append(ms)
            if r >= a.warmup and (r - a.warmup + 1) % 100 == 0:
                print(f"[run] {case}: {r - a.warmup + 1}/{a.runs} timed rounds "
                      f"({time.time() - t0:.0f} s)", flush=True)
            if r == a.warmup - 1:
                print(f"[run] {case}: warm-up done ({a.warmup} rounds, {time.time() - t0:.0f} s)", flush=True)
        print(f"[run] {case}: {a.runs} timed rounds x {len(kids)} engines in "
              f"{time.time() - t0:.0f} s", flush=True)
        outdir = OUT / "outputs"
        outdir.mkdir(parents=True, exist_ok=True)
        outs = {}
        for kid in kids:
            prefix = outdir / f"{case}.{kid.engine}.t{kid.threads}"
            for f in outdir.glob(prefix.name + ".*.f32"):
                f.unlink()
            kid.request(f"out {prefix}")
            outs[(kid.engine, kid.threads)] = read_outputs(prefix, meta["outputs"])
    finally:
        for kid in kids:
            kid.close()
    if REF not in outs:
        raise SystemExit(f"{case}: the reference engine {REF} did not run")
    ref = outs[REF]
    # The eager child (OpenBLAS) against the exporter's eager run (checked equal to the
    # golden, system BLAS): only rounding may differ, within SPEC §9's 1e-4.
    golden_ref = read_outputs(OUT / case / "ref", meta["outputs"])
    e = max(rel_err(ref[n], golden_ref[n]) for n in meta["outputs"])
    print(f"[run] {case}: eager child vs golden: max rel err {e:.1e}", flush=True)
    if e > 1e-4:
        raise SystemExit(f"{case}: the eager child disagrees with the golden ({e:.2e})")
    rows = []
    for kid in kids:
        errs = {n: rel_err(outs[(kid.engine, kid.threads)][n], ref[n]) for n in meta["outputs"]}
        extra = {}
        f32 = outs.get(("onnxruntime", kid.threads))
        if kid.engine == "onnxruntime-int8" and f32:   # the int8 model vs its float32 source
            extra["rel_err_vs_onnxruntime"] = {n: rel_err(outs[(kid.engine, kid.threads)][n], f32[n])
                                               for n in meta["outputs"]}
            summary = Path(int8_model(meta["onnx"]["path"]) + ".json")
            if summary.exists():
                q = json.loads(summary.read_text())
                extra["int8_model"] = {k: q[k] for k in ("rewritten", "gemm", "matmul",
                                                         "weights", "activations")}
        ms = sorted(kid.ms)
        q = statistics.quantiles(ms, n=10, method="inclusive")
        rows.append({"case": case, "engine": kid.engine, "threads": kid.threads,
                     "median_ms": statistics.median(ms), "p10_ms": q[0], "p90_ms": q[-1],
                     "max_rel_err": max(errs.values()), "rel_err": errs, "runs": len(ms),
                     "version": kid.ready.removeprefix("ready ").strip(),
                     "date": datetime.datetime.now().strftime("%Y-%m-%d %H:%M"), **extra})
    return rows


def speedups(rows):
    """speed-up = (fastest peer median at the same case and thread count) / median."""
    for r in rows:
        peers = [p["median_ms"] for p in rows if p["case"] == r["case"] and
                 p["threads"] == r["threads"] and not p["engine"].startswith("imutext") and
                 not p["engine"].endswith("-int8") and p["max_rel_err"] <= TOL]
        r["speedup_vs_best_peer"] = (min(peers) / r["median_ms"]) if peers else None


TOL = 1e-3   # SPEC §9 rotmat tolerance; the largest any output may differ by to count
TOL_BF16 = 3e-2  # SPEC §10, against the float32 reference, rotmat* exempt on random weights
# onnxruntime-int8 is onnxruntime's quantization scheme (per-tensor uint8 activations), not
# SPEC §11's, so no SPEC tolerance applies to it: this only flags a broken rewrite (wrong
# layout, scale or zero point give O(1) errors); rotmat* exempt on random weights (§10, §11).
TOL_INT8_PEER = 0.3
TOL_INT8 = 5e-2


def judged_err(r):
    """(error, tolerance) a row is judged by: bf16 rows at SPEC §10 without rotmat*."""
    if r["engine"].endswith("-bf16"):
        return max(v for n, v in r["rel_err"].items() if not n.startswith("rotmat")), TOL_BF16
    if r["engine"].endswith("-int8"):
        tol = TOL_INT8 if r["engine"].startswith("imutext") else TOL_INT8_PEER
        return max(v for n, v in r["rel_err"].items() if not n.startswith("rotmat") and n != "sim"), tol
    return r["max_rel_err"], TOL


def markdown(rows, info, skipped):
    lines = []
    for case in dict.fromkeys(r["case"] for r in rows):
        c = [r for r in rows if r["case"] == case]
        how = f"{c[0].get('runs')} timed rounds"
        if c[0].get("date"):
            how += f", measured {c[0]['date']}"
        if c[0].get("load"):
            how += f", {c[0]['load']}"
        lines += [f"**{case}** — {CASE_TITLES.get(case, case)} ({how})", ""]
        if case in CASE_NOTES:
            rr = [r for r in c if r["engine"] == "imutext" and r.get("version")]
            m = re.search(r"rows (\d+) of (\d+)", rr[0]["version"]) if rr else None
            rows_txt = (f"{m.group(1)} of the {m.group(2)} token rows" if m else
                        "not all token rows")
            lines += [CASE_NOTES[case].format(rows=rows_txt), ""]
        lines += [
                  "| engine | threads | median ms | p10 ms | p90 ms | speed-up vs best peer | max rel. error |",
                  "|---|---:|---:|---:|---:|---:|---:|"]
        for r in sorted((r for r in rows if r["case"] == case),
                        key=lambda r: (ENGINES.index(r["engine"]), r["threads"])):
            su = f"{r['speedup_vs_best_peer']:.2f}×" if r["speedup_vs_best_peer"] else "—"
            e, tol = judged_err(r)
            err = f"{e:.1e}" if r["engine"] != REF[0] or r["threads"] != REF[1] else "0 (reference)"
            if r["engine"].endswith("-bf16"):
                err += " (bf16, rotmat exempt)"
            if r["engine"].endswith("-int8"):
                sim = r["rel_err"].get("sim")
                err += f" (int8, rotmat and sim exempt; sim {sim:.1e})" if sim is not None else " (int8, rotmat exempt)"
            if e > tol:
                err += " **WRONG**"
            name = f"**{r['engine']}**" if r["engine"] == "imutext" else r["engine"]
            lines.append(f"| {name} | {r['threads']} | {r['median_ms']:.3f} | {r['p10_ms']:.3f} | "
                         f"{r['p90_ms']:.3f} | {su} | {err} |")
        lines.append("")
        q = [r for r in c if r["engine"] == "onnxruntime-int8"]
        if q:
            lines += [int8_note(q[0]), ""]
    for case, what, why in skipped:
        lines.append(f"- not measured: {case} / {what}: {why[:300]}")
    if skipped:
        lines.append("")
    return "\n".join(lines)


def int8_note(r):
    """The int8 ORT row's model and every output's error (vs eager, vs the float32 model)."""
    def errs(d):
        return ", ".join(f"{n} {v:.1e}" for n, v in d.items())
    m = r.get("int8_model", {})
    txt = ("onnxruntime-int8: the float32 ONNX model rewritten by `bench/peers/quantize_dynamic.py` "
           "into onnxruntime's `quantize_dynamic` graph")
    if m:
        txt += (f" ({m['rewritten']} Linears, {m['gemm']} Gemm + {m['matmul']} MatMul → "
                f"DynamicQuantizeLinear + MatMulInteger; weights {m['weights']}, activations "
                f"{m['activations']})")
    txt += f". Error per output vs eager: {errs(r['rel_err'])}"
    if r.get("rel_err_vs_onnxruntime"):
        txt += f"; vs the float32 ONNX model (onnxruntime row): {errs(r['rel_err_vs_onnxruntime'])}"
    return txt + "."


def ratio_lines(rows):
    out = []
    for case in dict.fromkeys(r["case"] for r in rows):
        for n in sorted({r["threads"] for r in rows if r["case"] == case}):
            ours = [r for r in rows if r["case"] == case and r["threads"] == n and r["engine"] == "imutext"]
            if ours:
                parts = []
                for r in rows:
                    if r["case"] == case and r["threads"] == n and r["engine"] != "imutext":
                        parts.append(f"{r['engine']} {r['median_ms'] / ours[0]['median_ms']:.1f}×")
                out.append(f"- {case}, {n} thread{'s' if n > 1 else ''}: imutext "
                           f"{ours[0]['median_ms']:.3f} ms; peers take " + ", ".join(parts) + " as long")
            f32 = [r for r in rows if r["case"] == case and r["threads"] == n and r["engine"] == "onnxruntime"]
            i8 = [r for r in rows if r["case"] == case and r["threads"] == n and r["engine"] == "onnxruntime-int8"]
            if f32 and i8:
                out.append(f"{'  ' if ours else ''}- {case}, {n} thread{'s' if n > 1 else ''}: "
                           f"onnxruntime-int8 {i8[0]['median_ms']:.3f} ms = "
                           f"{f32[0]['median_ms'] / i8[0]['median_ms']:.2f}× the speed of the "
                           f"float32 onnxruntime row ({f32[0]['median_ms']:.3f} ms)")
            ours8 = [r for r in rows if r["case"] == case and r["threads"] == n and r["engine"] == "imutext-int8"]
            if ours8 and i8:
                out.append(f"{'  ' if ours else ''}- {case}, {n} thread{'s' if n > 1 else ''}: "
                           f"imutext-int8 {ours8[0]['median_ms']:.3f} ms; onnxruntime-int8 takes "
                           f"{i8[0]['median_ms'] / ours8[0]['median_ms']:.1f}× as long")
    return "\n".join(out)


def section(rows, info, skipped, a):
    return "\n".join([
        "## Peer comparison", "",
        "imutext against PyTorch 1.13 (eager and TorchScript) and ONNX Runtime on the same "
        "exported base model and the same input window, measured in one interleaved run "
        "(`bench/peers/`). Time is the inference call inside each engine's own process; "
        "speed-up = fastest peer's median at the same thread count ÷ this row's median; "
        "max rel. error = max|a−b| / max|ref| over head output, rotmat, sigma (and sim; "
        "the clip case: the features) against PyTorch eager at 1 thread. "
        "onnxruntime-int8 is ONNX Runtime on the same model dynamically quantized as "
        "onnxruntime's `quantize_dynamic` does it (note under each table); it is not in the "
        "float32 speed-ups.", "",
        f"- date: {info['date']}",
        f"- machine: {info['cpu']}, {info['cores']} cores, shared "
        "(a VM shared with the host's other tenants; load average per case below)",
        f"- versions: {info['versions']}",
        f"- method: per case, the timed rounds given with it after {a.warmup} warm-up rounds "
        "(a case's engines all in one interleaved run; cases may come from separate runs, "
        "each case's date and load are given with it), engines interleaved "
        f"(each round every engine once, seeded random order), {a.gap_ms:g} ms pause before each "
        "request (idle OpenMP / ORT pools spin a few ms after a run); "
        "OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE unset for the peer processes only; "
        "PyTorch with `torch.set_num_threads(n)`, one inter-op thread, "
        "OMP_NUM_THREADS = OPENBLAS_NUM_THREADS = n; ONNX Runtime CPU EP, "
        "graphOptimizationLevel 'all', intraOpNumThreads n",
        f"- command: `{info['command']}`" + (f" (older cases: {info['older']})"
                                             if info.get("older") else ""), "",
        markdown(rows, info, skipped),
        "Ratios (peer median ÷ imutext median):", "",
        ratio_lines(rows), "",
        "![peer comparison](peers/results.png)", ""])


def replace_section(path, text, heading="## Peer comparison"):
    """Replace the section starting at `heading` (up to the next '## ' heading) or append it."""
    old = path.read_text() if path.exists() else ""
    pat = re.compile(rf"^{re.escape(heading)}\n.*?(?=^## |\Z)", re.S | re.M)
    new = pat.sub(lambda _: text.rstrip("\n") + "\n\n", old, count=1) if pat.search(old) else \
        old.rstrip("\n") + "\n\n" + text.rstrip("\n") + "\n"
    path.write_text(new.rstrip("\n") + "\n")


def chart(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cases = list(dict.fromkeys(r["case"] for r in rows))
    fig, axes = plt.subplots(1, len(cases), figsize=(6.2 * len(cases), 4.2), squeeze=False)
    colors = {1: "#4c72b0", 2: "#dd8452"}
    for ax, case in zip(axes[0], cases):
        threads = sorted({r["threads"] for r in rows if r["case"] == case})
        width = 0.8 / len(threads)
        for j, n in enumerate(threads):
            xs, meds, lo, hi = [], [], [], []
            for i, e in enumerate(ENGINES):
                r = [r for r in rows if r["case"] == case and r["engine"] == e and r["threads"] == n]
                if r:
                    xs.append(i + (j - (len(threads) - 1) / 2) * width)
                    meds.append(r[0]["median_ms"])
                    lo.append(r[0]["median_ms"] - r[0]["p10_ms"])
                    hi.append(r[0]["p90_ms"] - r[0]["median_ms"])
            bars = ax.bar(xs, meds, width, yerr=[lo, hi], capsize=3, color=colors.get(n),
                          label=f"{n} thread{'s' if n > 1 else ''}")
            ax.bar_label(bars, labels=[f"{m:.2f}" for m in meds], fontsize=7, padding=2)
        ax.set_xticks(range(len(ENGINES)), ENGINES, fontsize=8, rotation=20, ha="right")
        ax.set_ylabel("ms per window (median, p10–p90)")
        ax.set_title(CASE_TITLES.get(case, case), fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def machine_info(a, rows):
    cpu = sh("lscpu | sed -n 's/^Model name: *//p'") or platform.processor()
    cores = sh("nproc") or str(os.cpu_count())
    ready = {}
    for r in rows:
        ready.setdefault(r["engine"], r["version"])
    parts = []
    if "imutext" in ready:   # "imutext avx512 threads 1"
        commit = sh(f"git -C {ROOT} rev-parse --short HEAD")
        dirty = "+local changes" if sh(f"git -C {ROOT} status --porcelain -uno -- model kernels") else ""
        parts.append(f"imutext {commit}{dirty} ({ready['imutext'].split()[1]} kernels, "
                     f"{sh('c++ --version | head -1')})")
    if "pytorch-eager" in ready:   # "torch 1.13.0a0 eager intra=1 openblas=0.3.21 core=X threads=1"
        kv = dict(w.split("=", 1) for w in ready["pytorch-eager"].split() if "=" in w)
        blas = (f"OpenBLAS {kv['openblas']} (core {kv['core']})" if "openblas" in kv
                else kv.get("blas", "?"))
        parts.append(f"PyTorch {ready['pytorch-eager'].split()[1]} (Debian) with {blas}")
    if "onnxruntime" in ready:
        parts.append(f"{ready['onnxruntime']} (Node {sh('node --version')})")
    parts.append(f"Python {platform.python_version()}, NumPy {np.__version__}")
    return {"date": datetime.datetime.now().strftime("%Y-%m-%d %H:%M"), "cpu": cpu, "cores": cores,
            "versions": "; ".join(parts), "command": a.command}


JSON_KEYS = ("case", "engine", "threads", "median_ms", "p10_ms", "p90_ms", "max_rel_err",
             "speedup_vs_best_peer", "rel_err", "rel_err_vs_onnxruntime", "int8_model", "runs",
             "date", "load", "version", "command")


def merge_previous(rows, a):
    """Rows of this run, plus results.json's rows of the cases not run now (kept as they
    were measured), in case order online, offline, clip."""
    for r in rows:
        r["command"] = a.command
    path = HERE / "results.json"
    old = json.loads(path.read_text()) if path.exists() and not a.no_merge else []
    now = {r["case"] for r in rows}
    merged = [r for r in old if r["case"] not in now] + rows
    order = list(CASE_TITLES)
    merged.sort(key=lambda r: order.index(r["case"]) if r["case"] in order else len(order))
    return merged


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default="online,offline")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--gap-ms", type=float, default=10.0)
    ap.add_argument("--imutext-peer", default=str(ROOT / "build-peers" / "imutext_peer"))
    ap.add_argument("--openblas-dir", default="", help="directory with OpenBLAS's libblas.so.3 "
                    "for the PyTorch children (empty: the system BLAS)")
    ap.add_argument("--command", default="bash bench/peers/run.sh")
    ap.add_argument("--no-merge", action="store_true", help="drop results.json's rows of the "
                    "cases not run now (default: keep them, replace only the cases run)")
    ap.add_argument("--no-write", action="store_true", help="print only; leave RESULTS.md, "
                    "results.json and results.png alone")
    a = ap.parse_args()
    a.threads = [int(x) for x in a.threads.split(",")]
    if a.runs < 300:
        print("[run] note: fewer than 300 timed runs", flush=True)
    rows, skipped = [], []
    a.load_before = os.getloadavg()
    for case in a.cases.split(","):
        rows += bench_case(case, a, skipped)
    load = "load average (1 min) {:.1f} at start, {:.1f} at end".format(
        a.load_before[0], os.getloadavg()[0])
    for r in rows:
        r["load"] = load
    info = machine_info(a, rows)
    info["load"] = load
    rows = merge_previous(rows, a)
    older = sorted({r.get("command") for r in rows if r.get("command") and r.get("command") != a.command})
    info["older"] = "; ".join(f"`{c}`" for c in older)
    dates = sorted({r["date"] for r in rows if r.get("date")})
    if len(dates) > 1:
        info["date"] = f"{dates[0]} – {dates[-1]} (per case below)"
    speedups(rows)
    md = section(rows, info, skipped, a)
    print(md)
    if a.no_write:
        return
    (HERE / "results.json").write_text(json.dumps(
        [{k: r[k] for k in JSON_KEYS if k in r} for r in rows], indent=1) + "\n")
    chart(rows, HERE / "results.png")
    replace_section(ROOT / "bench" / "RESULTS.md", md)
    print("[run] wrote bench/peers/results.json, bench/peers/results.png, bench/RESULTS.md "
          "(## Peer comparison)", flush=True)


if __name__ == "__main__":
    main()
