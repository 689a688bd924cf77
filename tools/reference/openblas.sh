# Sourced, not run: private_openblas DIR makes sure Debian's OpenBLAS (libopenblas0-openmp)
# is extracted under DIR and prints the directory that holds its libblas.so.3.
#
# Debian's PyTorch links the system libblas.so.3, which here is the reference BLAS
# (~2 GFLOP/s). A process that wants PyTorch at speed (the peer benchmark, training)
# puts this directory on its own LD_LIBRARY_PATH; the machine's BLAS selection is not
# changed. The OpenMP build: it shares PyTorch's libgomp pool, where the pthread
# build's own pool fights the OpenMP one at 2 threads.
private_openblas() {
  local dir=$1 lib=$1/usr/lib/x86_64-linux-gnu/openblas-openmp
  [[ $(uname -m) == aarch64 ]] && lib=$dir/usr/lib/aarch64-linux-gnu/openblas-openmp
  if [[ ! -e $lib/libblas.so.3 ]]; then
    echo "== OpenBLAS (apt-get download libopenblas0-openmp, extract to $dir)" >&2
    mkdir -p "$dir/deb"
    (cd "$dir/deb" && rm -f ./*.deb && apt-get download libopenblas0-openmp 2>&1 |
      grep -v "^W: Download is performed unsandboxed" >&2 || true)
    dpkg-deb -x "$dir"/deb/libopenblas0-openmp_*.deb "$dir"
  fi
  [[ -e $lib/libblas.so.3 ]] || { echo "no libblas.so.3 under $lib" >&2; return 1; }
  echo "$lib"
}
