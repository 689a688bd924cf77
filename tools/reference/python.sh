#!/usr/bin/env bash
# The reference's interpreter: /usr/bin/python3 (Debian's PyTorch 1.13) on Debian's
# reference BLAS and LAPACK (packages libblas3, liblapack3), whichever library the
# machine's libblas.so.3 alternative points to. Debian's PyTorch calls the system
# libblas.so.3 for every float32 and float64 matmul; OpenBLAS (the alternative a bare
# Debian 12 gets once anything pulls in libopenblas0, e.g. libxsimd-dev through
# python3-pythran) sums in another order, so the same export gives other bits and a
# bf16 golden another rounding pattern. Pinned here, every golden make_defaults.sh
# writes is the same file on every Debian 12 (tools/reference/check_regen.sh compares
# byte for byte). Training and the peer benchmark ask for OpenBLAS privately instead
# (openblas.sh): their outputs are not regenerated.
#   tools/reference/python.sh SCRIPT.py ARGS...   (any /usr/bin/python3 arguments)
set -euo pipefail
multiarch=$(/usr/bin/python3 -c 'import sysconfig; print(sysconfig.get_config_var("MULTIARCH"))')
blas=/usr/lib/$multiarch/blas lapack=/usr/lib/$multiarch/lapack
for f in "$blas/libblas.so.3" "$lapack/liblapack.so.3"; do
  [[ -e $f ]] || { echo "python.sh: $f missing (apt-get install libblas3 liblapack3)" >&2; exit 2; }
done
export IMUTEXT_REFERENCE_BLAS=$blas/libblas.so.3
LD_LIBRARY_PATH=$blas:$lapack${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH} exec /usr/bin/python3 "$@"
