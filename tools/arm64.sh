#!/usr/bin/env bash
# ARM64 under emulation (docs/arm64.md): cross-builds the library and the test binary
# for aarch64-linux-gnu (cmake/aarch64-linux-gnu.cmake, GoogleTest from Debian's
# /usr/src/googletest) into build-arm64/, runs a subset of the suite under qemu-aarch64,
# and prints the static profile of the NEON GEMM micro-kernels (tools/neon_report.py;
# qemu gives no meaningful timings). The subset: every NEON variant's kernel tests (f32,
# bf16 and int8: the sdot variant and the plain-NEON one, HWCAP_ASIMDDP being set by
# qemu's default -cpu max), the variant tables, the tiny and base online goldens at 1 and 2 threads
# (session and every traced tensor), the tiny offline golden, the bf16 goldens and
# plans on neon, and 1 vs 2 threads bit-identical. Each
# pattern states how many tests it must match (tools/gtest_filter.sh), and a skipped
# test (a missing base golden: run tools/quickstart.sh --setup first) is a failure.
#   bash tools/arm64.sh
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BUILD=${IMUTEXT_ARM64_BUILD:-$ROOT/build-arm64}
# On first use: the cross toolchain, the emulator, GoogleTest's sources and the cross
# build's libraries (multiarch arm64 packages).
source "$ROOT/tools/packages.sh"
need_arch arm64
need_packages "${IMUTEXT_BUILD_PACKAGES[@]}" g++-aarch64-linux-gnu binutils-aarch64-linux-gnu \
  qemu-user googletest zlib1g-dev:arm64 libxsimd-dev:arm64

echo "== cross-build ($BUILD)"
cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_TOOLCHAIN_FILE="$ROOT/cmake/aarch64-linux-gnu.cmake" \
  -DIMUTEXT_GTEST_SOURCE=/usr/src/googletest -DIMUTEXT_BUILD_BENCH=OFF > /dev/null
cmake --build "$BUILD" -j"$(nproc)" --target imutext_tests imutext_cli

# The emulator line of the toolchain file, as a wrapper gtest_filter.sh can execute.
RUN="$BUILD/imutext_tests.qemu"
cat > "$RUN" << EOF
#!/bin/sh
exec qemu-aarch64 -L /usr/aarch64-linux-gnu -E LD_LIBRARY_PATH=/usr/aarch64-linux-gnu/lib "$BUILD/imutext_tests" "\$@"
EOF
chmod +x "$RUN"

TESTS=(
  '*neon*>=64'  # every NEON variant of each family (TEST_P), SessionGolden, PlanIsa, Bf16Golden on neon
  '*bf16_gemm_4x16_neon*>=11'  # the NEON bf16 GEMM's kernel tests (9 Gemm.*, 2 Bf16Gemm.*)
  '*i8_gemm_4x16_neondot*>=14' '*i8_gemm_2x16_neon*>=14'  # the NEON int8 GEMMs (10 Gemm.*, 4 I8Gemm.*)
  'All/Bf16Golden.*/tiny_*_neon>=6' 'All/Bf16Golden.*/base_online_t2_neon>=1'  # bf16 goldens (5e-3)
  'Bf16Plan.*>=3'  # bf16 plans on scalar and neon, 1 vs 2 threads, the errors
  'GemmTable.*>=3' 'SoftmaxTable.*>=1'
  'All/FastGolden.*/tiny_online_default_threads*>=2' 'All/FastGolden.*/base_online_threads*>=2'
  'Session.BitIdenticalAcrossThreadCountsAndRuns>=1'
  'Golden.TinyOnlineDefault>=1'  # the plain engine (scalar references) once
)
# The NEON SessionGolden tests of the large files beyond base_online are left out (the
# base offline CLIP tower and stress variant: minutes under emulation, same kernels), and
# the 1-thread base online bf16 golden (the 2-thread one runs the same kernels).
EXCLUDE='-All/SessionGolden.*/base_offline_*:All/SessionGolden.*/base_online_stress_*'
EXCLUDE+=':All/Bf16Golden.*/base_online_t1_neon'
# The plain-NEON int8 GEMM is not what neon runs where the core has sdot (qemu's has).
EXCLUDE+=':All/Gemm.DispatchRunsDefaultVariant/i8_gemm_2x16_neon'
filter=$(bash "$ROOT/tools/gtest_filter.sh" "$RUN" "${TESTS[@]}")
echo "== tests under qemu-aarch64"
log="$BUILD/arm64_tests.log"
"$RUN" --gtest_filter="$filter$EXCLUDE" | tee "$log" | grep -E '^\[ +(OK|FAILED|SKIPPED) \]|^\[==|PASSED'
if grep -q '^\[  SKIPPED \]' "$log"; then
  echo "arm64.sh: tests were skipped (base files missing? tools/quickstart.sh --setup makes them)" >&2
  exit 1
fi
grep -q '^\[  PASSED  \]' "$log" && ! grep -q '^\[  FAILED  \]' "$log"

echo "== static profile of the NEON micro-kernels (no timings from emulation)"
/usr/bin/python3 "$ROOT/tools/neon_report.py" "$BUILD"
