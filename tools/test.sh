#!/usr/bin/env bash
# Command 2 of the README: the whole test suite (C++ GoogleTest via ctest, and the
# PyTorch reference's own tests). Builds first if needed.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BUILD=${IMUTEXT_BUILD:-$ROOT/build}
cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$BUILD" -j"$(nproc)"
echo "== format (.clang-format)"
bash tools/format.sh --check
echo "== reference tests (PyTorch)"
/usr/bin/python3 -m unittest discover -s tools/reference -p 'test_*.py'
echo "== weights regeneration (make_defaults.sh, byte for byte, weights/README.md)"
bash tools/reference/check_regen.sh
echo "== engine tests (ctest)"
ctest --test-dir "$BUILD" --output-on-failure -j"$(nproc)"
