#!/usr/bin/env bash
# libFuzzer runs (docs/robustness.md): builds tests/fuzz/fuzz_* with clang-14
# (-fsanitize=fuzzer,address,undefined; coverage on the whole library), makes seed
# corpora from the committed files (tests/fuzz/make_seeds.py), and runs every target
# for a bounded time. Fails on any crash, leak, timeout, out-of-memory or sanitizer
# report; the offending input is left in build-fuzz/artifacts/<target>/ (keep it under
# tests/fuzz/regressions/<target>/ once fixed, with <input>.expect stating "accepted" or
# "refused: <text of the message>": tests/model/io/test_corruption.cpp replays it and checks).
#   tools/fuzz.sh [seconds per target (60)] [target...]
# IMUTEXT_JOBS (default 2) targets run at a time.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
SECS=${1:-${IMUTEXT_FUZZ_SECONDS:-60}}
shift || true
B=$ROOT/build-fuzz
JOBS=${IMUTEXT_JOBS:-2}

source "$ROOT/tools/packages.sh"
need_packages "${IMUTEXT_BUILD_PACKAGES[@]}" clang-14 libclang-rt-14-dev llvm-14  # llvm-14: the symbolizer

echo "== fuzz build ($B, clang-14)"
cmake -S "$ROOT" -B "$B" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
  -DIMUTEXT_FUZZ=ON -DIMUTEXT_BUILD_TESTS=OFF -DIMUTEXT_BUILD_BENCH=OFF -DIMUTEXT_BUILD_PYTHON=OFF > /dev/null
cmake --build "$B" -j"$JOBS"
targets=("$@")
if ((${#targets[@]} == 0)); then
  for f in "$B"/fuzz_*; do [[ -x $f ]] && targets+=("$(basename "$f" | sed 's/^fuzz_//')"); done
  # Every tests/fuzz/fuzz_*.cpp has its binary: the glob must not run fewer targets.
  want=$(find tests/fuzz -maxdepth 1 -name 'fuzz_*.cpp' | wc -l)
  if ((${#targets[@]} < want || want == 0)); then
    echo "fuzz.sh: ${#targets[@]} fuzz binaries in $B, expected $want (tests/fuzz/fuzz_*.cpp)"
    exit 1
  fi
fi
for t in "${targets[@]}"; do
  [[ -x $B/fuzz_$t ]] || {
    echo "fuzz.sh: no fuzz target $t ($B/fuzz_$t)"
    exit 2
  }
done
/usr/bin/python3 tests/fuzz/make_seeds.py "$B/corpus" > /dev/null

# Each libFuzzer process is single-threaded: run JOBS targets at a time (each still gets
# its SECS), then judge them in order.
fuzz_one() {
  local t=$1 rc=0
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$B/fuzz_$t" -max_total_time="$SECS" -timeout=20 -rss_limit_mb=2560 -max_len=524288 \
    -print_final_stats=1 -artifact_prefix="$B/artifacts/$t/" "$B/corpus/$t" > "$B/fuzz_$t.log" 2>&1 || rc=$?
  echo "$rc" > "$B/fuzz_$t.rc"
}
for t in "${targets[@]}"; do
  mkdir -p "$B/corpus/$t" "$B/artifacts/$t"
  rm -f "$B/fuzz_$t.rc"
  while (($(jobs -rp | wc -l) >= JOBS)); do wait -n || true; done
  echo "== fuzz_$t: ${SECS} s"
  fuzz_one "$t" &
done
wait

fail=0
summary=()
for t in "${targets[@]}"; do
  log=$B/fuzz_$t.log
  rc=$(cat "$B/fuzz_$t.rc" 2> /dev/null || echo 1)
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || echo "?")
  if ((rc == 0)) && ! [[ $execs =~ ^[0-9]+$ && $execs -gt 0 ]]; then
    rc=1  # a run that executed no input checked nothing
    echo "!! fuzz_$t executed no input ($execs); log $log"
  fi
  if ((rc != 0)); then
    fail=1
    echo "!! fuzz_$t FAILED (exit $rc); log $log; artifacts:"
    ls "$B/artifacts/$t/"
    grep -E 'ERROR|FUZZ FINDING|SUMMARY|runtime error' "$log" | head -20
  fi
  summary+=("fuzz_$t: $execs executions in ${SECS} s, coverage $cov edges, exit $rc")
done
echo "== fuzz summary"
printf '%s\n' "${summary[@]}"
exit $fail
