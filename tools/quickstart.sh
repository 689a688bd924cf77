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

PACKAGES=(build-essential cmake ninja-build pkg-config git
          libeigen3-dev libxsimd-dev nlohmann-json3-dev libgtest-dev libgmock-dev
          libbenchmark-dev libdnnl-dev libxnnpack-dev libpthreadpool-dev  # kernel bench peers
          zlib1g-dev python3-torch python3-numpy python3-matplotlib
          clang-14 libclang-rt-14-dev libomp-14-dev  # sanitizers and fuzzing
          clang-format-14                           # the format check of command 2
          pybind11-dev python3-pybind11 python3-dev  # the Python module
          g++-aarch64-linux-gnu binutils-aarch64-linux-gnu qemu-user googletest  # tools/arm64.sh
          zlib1g-dev:arm64 libxsimd-dev:arm64)      # the cross build's libraries (multiarch)
# Installed without recommends (Blender's pull in desktop packages a batch check needs
# none of): Blender loads the exported BVH in command 2 (ctest blender_bvh).
LEAN_PACKAGES=(blender)
missing=() missing_lean=()
installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }
for p in "${PACKAGES[@]}"; do installed "$p" || missing+=("$p"); done
for p in "${LEAN_PACKAGES[@]}"; do installed "$p" || missing_lean+=("$p"); done
SUDO=; [[ $(id -u) -ne 0 ]] && SUDO=sudo
if ! dpkg --print-foreign-architectures | grep -qx arm64; then
  echo "== dpkg --add-architecture arm64 (multiarch arm64 libraries for the cross build)"
  $SUDO dpkg --add-architecture arm64
fi
if ((${#missing[@]} + ${#missing_lean[@]})); then
  echo "== apt-get install ${missing[*]} ${missing_lean[*]}"
  $SUDO apt-get update -q
  if ((${#missing[@]})); then DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q "${missing[@]}"; fi
  if ((${#missing_lean[@]})); then
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing_lean[@]}"
  fi
fi

echo "== build ($BUILD)"
cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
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
