#!/usr/bin/env bash
# Sanitizer runs (docs/robustness.md):
#   1. ASan + UBSan (clang-14, RelWithDebInfo, -fno-sanitize-recover): the whole
#      GoogleTest suite through ctest, leak detection on. (clang: the instrumented
#      build took 433 s of CPU here; gcc 12's was several times that.)
#   2. TSan (clang-14): the concurrency tests (the thread team's barrier, two Sessions
#      on two std::threads, 2- and 3-thread sessions bit-identical to 1-thread ones,
#      goldens on 2 threads, Stream, the tokenizer's shared cache). The library's
#      threads are its own (model/graph/team.h: std::thread, std::atomic), so TSan sees
#      every barrier and checks that no op of the plan touches what another thread
#      wrote without one between (the plan's derived barriers, by-frames splits
#      included). Nothing is suppressed.
#   3. filters (not in the default): checks the TSan filter's counts (below) against
#      an existing Release test binary ($IMUTEXT_TESTS_BIN, default build/imutext_tests)
#      without building or running anything; ctest runs it (sanitize_filters).
# Every filtered step states how many tests it must match: a pattern matching fewer
# (a renamed suite, a generator-less parameterised suite) fails the step
# (tools/gtest_filter.sh) instead of running nothing.
#   tools/sanitize.sh [asan|tsan|filters]...     (default: asan tsan)
# Build dirs build-asan, build-tsan; IMUTEXT_JOBS (default 2) parallel jobs.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
JOBS=${IMUTEXT_JOBS:-2}
steps=("$@")
# The TSan step's tests: each pattern with the fewest tests it may match (today's
# counts; raise them when tests are added).
TSAN_TESTS=('Team.*>=6' 'Session.*>=9' 'All/SessionGolden.*tiny*>=24' 'Stream.*>=6' '*Thread*>=3' '*Concurren*>=1')
((${#steps[@]})) || steps=(asan tsan)
source "$ROOT/tools/packages.sh"
[[ " ${steps[*]} " == *" asan "* || " ${steps[*]} " == *" tsan "* ]] &&
  need_packages "${IMUTEXT_BUILD_PACKAGES[@]}" libgtest-dev libgmock-dev clang-14 libclang-rt-14-dev \
    llvm-14  # llvm-symbolizer: reports with file and line

run_asan() {
  local B=$ROOT/build-asan
  echo "== ASan+UBSan build ($B)"
  cmake -S "$ROOT" -B "$B" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
    -DIMUTEXT_SANITIZE=address,undefined -DIMUTEXT_BUILD_BENCH=OFF -DIMUTEXT_BUILD_PYTHON=OFF > /dev/null
  cmake --build "$B" -j"$JOBS"
  # install_and_consume builds an uninstrumented consumer against the installed
  # (instrumented) library: it cannot link without -fsanitize, so it is left out here
  # (the Release suite of tools/test.sh runs it).
  echo "== ASan+UBSan: the whole suite (but install_and_consume)"
  # The exclusion must name exactly one test (a rename would exclude nothing).
  local excluded
  excluded=$(ctest --test-dir "$B" -N -R '^install_and_consume$' | sed -n 's/^Total Tests: *//p')
  [[ $excluded == 1 ]] || {
    echo "sanitize.sh: the exclusion '^install_and_consume$' matches ${excluded:-0} tests, expected 1"
    exit 1
  }
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:detect_stack_use_after_return=1:strict_init_order=1 \
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir "$B" --output-on-failure -j"$JOBS" --timeout 900 -E '^install_and_consume$'
}

run_tsan() {
  local B=$ROOT/build-tsan
  echo "== TSan build ($B, clang-14)"
  cmake -S "$ROOT" -B "$B" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
    -DIMUTEXT_SANITIZE=thread -DIMUTEXT_BUILD_BENCH=OFF -DIMUTEXT_BUILD_PYTHON=OFF > /dev/null
  cmake --build "$B" -j"$JOBS" --target imutext_tests
  echo "== TSan: concurrency tests"
  local filter
  filter=$(bash "$ROOT/tools/gtest_filter.sh" "$B/imutext_tests" "${TSAN_TESTS[@]}")
  TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1:history_size=4 \
    "$B/imutext_tests" --gtest_filter="$filter-*Cli*"  # the TSan build has no CLI binary: no CLI test
}

run_filters() {
  local bin=${IMUTEXT_TESTS_BIN:-$ROOT/build/imutext_tests}
  echo "== TSan filter against $bin"
  bash "$ROOT/tools/gtest_filter.sh" "$bin" "${TSAN_TESTS[@]}" > /dev/null
}

for s in "${steps[@]}"; do
  start=$SECONDS
  case $s in
    asan) run_asan ;;
    tsan) run_tsan ;;
    filters) run_filters ;;
    *) echo "sanitize.sh: unknown step $s (asan, tsan, filters)"; exit 2 ;;
  esac
  echo "== $s: $((SECONDS - start)) s"
done
