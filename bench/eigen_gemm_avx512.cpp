// Eigen compiled for AVX-512 (see gemm_eigen.h). GCC 12 flags its own
// _mm512_undefined_* as "maybe uninitialized" inside Eigen's kernels: a false positive.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include "bench/gemm_eigen.h"
#define EIGEN_LINEAR_NAME eigen_linear_avx512
#include "bench/eigen_linear.inc"
