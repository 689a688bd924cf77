"""Windows with pauses between them, as a streaming application sees them: persistent
imutext_peer processes (one per binary × threads × adapt), one window per request in a
seeded random order per round, --gap-ms before each; median / p10 / p90 ms per process
and its team's stats (solo runs, futex sleeps). For A/B of team changes in the regime of
bench/peers/run.sh (bench/RESULTS.md, "Waking the team"). Run with /usr/bin/python3:

  bench/peers/gap_driver.py --peer old=/tmp/old_peer --peer new=build-peers/imutext_peer \
      --configs 1:1,2:1,2:0 [--gap-ms 10] [--rounds 320] [--weights W --inputs DIR]

--configs: threads:adapt pairs, each run with every --peer.
"""
import argparse
import random
import statistics
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--peer", action="append", required=True, help="NAME=PATH of an imutext_peer binary")
    ap.add_argument("--configs", default="1:1,2:1,2:0")
    ap.add_argument("--gap-ms", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=320)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--weights", default=str(ROOT / "weights" / "base_online.safetensors"))
    ap.add_argument("--inputs", default=str(ROOT / "bench" / "peers" / "out" / "online"))
    a = ap.parse_args()
    peers = [p.split("=", 1) for p in a.peer]
    configs = [tuple(int(x) for x in c.split(":")) for c in a.configs.split(",")]
    kids = {}
    for name, path in peers:
        for t, adapt in configs:
            cmd = [path, "--weights", a.weights, "--inputs", a.inputs, "--threads", str(t), "--adapt", str(adapt)]
            p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
            line = p.stdout.readline()
            if not line.startswith("ready"):
                raise SystemExit(f"gap_driver: {path} did not start: {line!r}")
            kids[(name, t, adapt)] = p
    times = {k: [] for k in kids}
    order = random.Random(1)
    for r in range(a.rounds):
        for k in order.sample(list(kids), len(kids)):
            time.sleep(a.gap_ms / 1e3)
            p = kids[k]
            p.stdin.write("run\n")
            ms = float(p.stdout.readline().split()[-1])
            if r >= a.warmup:
                times[k].append(ms)
    for (name, t, adapt), p in kids.items():
        p.stdin.write("stats\n")
        stats = p.stdout.readline().strip()
        p.stdin.write("quit\n")
        x = sorted(times[(name, t, adapt)])
        print(f"{name:8s} threads {t} adapt {adapt}: median {statistics.median(x):.3f} p10 {x[len(x) // 10]:.3f} "
              f"p90 {x[9 * len(x) // 10]:.3f} ms ({stats})")


if __name__ == "__main__":
    main()
