#!/usr/bin/env bash
# train.py with Debian's OpenBLAS in this process only (tools/reference/openblas.sh):
# base's training step takes ~0.3 s on two cores with it and ~7 s with the reference
# BLAS Debian's PyTorch links by default (measured 2026-12-16, AMD EPYC, 10 steps).
#   bash tools/reference/train.sh --variant online --config base --seed 1 --out …
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
source "$HERE/openblas.sh"
OB=$(private_openblas "$HERE/../../build-openblas")
LD_LIBRARY_PATH=$OB${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH} exec /usr/bin/python3 "$HERE/train.py" "$@"
