#pragma once
// Eigen's GEMM at the benchmark shapes: y = x·Wᵀ + b with row-major Maps, compiled
// twice (bench_gemm.cpp at the x86-64-v3 baseline, eigen_gemm_avx512.cpp with the
// AVX-512 flags, since Eigen picks its vector width at compile time).
namespace imutext::bench {
void eigen_linear_avx2(const float* x, const float* w, const float* b, float* y, int M, int N, int K);
void eigen_linear_avx512(const float* x, const float* w, const float* b, float* y, int M, int N, int K);
}  // namespace imutext::bench
