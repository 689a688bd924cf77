#pragma once
// Vector element-wise math for AVX2+FMA code (the x86-64-v3 baseline). Same method
// and constants as activation_avx512.h (erfc via Numerical Recipes' erfcc, exp by
// Cody–Waite and a degree-7 polynomial); see that file for the error analysis. The
// one difference: 2^n is built in the exponent field, so exp's argument is clamped at
// −87 (exp(−87) ≈ 1.6e-38), which changes erf and GELU by less than 1e-37.
// Intrinsics rather than xsimd to keep the two ISA versions line-for-line alike.
#include <immintrin.h>

namespace imutext {

inline __m256 exp_nonpos_avx2(__m256 x) {
  x = _mm256_max_ps(x, _mm256_set1_ps(-87.f));
  const __m256 n = _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(1.44269504088896341f)),
                                   _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693145751953125f), x);
  r = _mm256_fnmadd_ps(n, _mm256_set1_ps(1.428606765330187e-06f), r);
  __m256 p = _mm256_set1_ps(1.f / 5040.f);
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f / 720.f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f / 120.f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f / 24.f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f / 6.f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(0.5f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f));
  const __m256i e = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
  return _mm256_mul_ps(p, _mm256_castsi256_ps(e));
}

inline __m256 erfc_nonneg_avx2(__m256 z) {
  const __m256 one = _mm256_set1_ps(1.f);
  const __m256 t = _mm256_div_ps(one, _mm256_fmadd_ps(z, _mm256_set1_ps(0.5f), one));
  __m256 p = _mm256_set1_ps(0.17087277f);
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(-0.82215223f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(1.48851587f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(-1.13520398f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(0.27886807f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(-0.18628806f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(0.09678418f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(0.37409196f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(1.00002368f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(-1.26551223f));
  const __m256 arg = _mm256_fnmadd_ps(z, z, p);
  return _mm256_mul_ps(t, exp_nonpos_avx2(arg));
}

inline __m256 abs_avx2(__m256 x) {
  return _mm256_andnot_ps(_mm256_set1_ps(-0.f), x);
}

inline __m256 erf_avx2(__m256 x) {
  const __m256 r = _mm256_sub_ps(_mm256_set1_ps(1.f), erfc_nonneg_avx2(abs_avx2(x)));
  return _mm256_or_ps(r, _mm256_and_ps(x, _mm256_set1_ps(-0.f)));
}

inline __m256 gelu_avx2(__m256 x) {
  const __m256 z = _mm256_mul_ps(abs_avx2(x), _mm256_set1_ps(0.70710678118654752f));
  const __m256 e = _mm256_mul_ps(_mm256_set1_ps(0.5f), erfc_nonneg_avx2(z));
  const __m256 xe = _mm256_mul_ps(x, e);
  __m256 pos = _mm256_sub_ps(x, xe);
  pos = _mm256_blendv_ps(pos, x, _mm256_cmp_ps(e, _mm256_setzero_ps(), _CMP_EQ_OQ));
  return _mm256_blendv_ps(xe, pos, _mm256_cmp_ps(x, _mm256_setzero_ps(), _CMP_GT_OQ));
}

}  // namespace imutext
