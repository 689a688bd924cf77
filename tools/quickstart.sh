#!/usr/bin/env bash
# Command 1 of the README: install what is needed (Debian 12, apt), build, make the
# default model files, and run the main job (the base online model streaming the
# shipped sample IMU sequence, checked against the PyTorch reference).
#   sudo bash tools/quickstart.sh            # everything
#   sudo bash tools/quickstart.sh --setup    # install, build, model files; no main job
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BUILD=${IMUTEXT_BUILD:-$ROOT/build}

# What building and the main job need (tools/packages.sh); command 2 installs the test
# tooling on its first run.
source tools/packages.sh
need_packages "${IMUTEXT_BUILD_PACKAGES[@]}"

echo "== build ($BUILD)"
# The library, the CLI and the examples; command 2 (tools/test.sh) turns the tests, the
# kernel benchmarks and the Python module on in the same build directory, and a build
# directory configured before keeps what it has.
first=(); [[ -e $BUILD/CMakeCache.txt ]] ||
  first=(-DIMUTEXT_BUILD_TESTS=OFF -DIMUTEXT_BUILD_BENCH=OFF -DIMUTEXT_BUILD_PYTHON=OFF)
cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release "${first[@]}" > /dev/null
cmake --build "$BUILD" -j"$(nproc)"

echo "== default model files (base, fixed seeds; tiny ones are committed)"
bash tools/reference/make_defaults.sh --base

[[ "${1:-}" == "--setup" ]] && exit 0

echo "== main job: base online model, SPEC §8 streaming over weights/sample_imu.safetensors"
"$BUILD/imutext" run --weights weights/base_online.safetensors \
  --input weights/sample_imu.safetensors --output "$BUILD/sample_poses.safetensors" \
  --reference weights/sample_imu.ref.base_online.safetensors

echo "== main job, accuracy: the trained online model (trained on synthetic motion, weights/README.md),"
echo "   SPEC §8 streaming over the held-out synthetic weights/heldout/ (motion.py --seed 7 --seconds 20"
echo "   --mounting: calibrated from its 1 s T-pose), against its ground truth"
"$BUILD/imutext" eval --weights weights/trained_online.safetensors --input weights/heldout/imu.safetensors \
  --truth weights/heldout/truth.safetensors --calibrate-tpose 1
