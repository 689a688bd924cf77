#pragma once
// Vector element-wise math for AVX-512 translation units (*_avx512.cpp only: this
// header needs -mavx512f/dq and must not be included from baseline code).
// Intrinsics rather than xsimd: xsimd 8.1 has no AVX-512 scalef/fixup and no masks.
//
// erf and GELU go through one erfc kernel for z ≥ 0 (Numerical Recipes' erfcc,
// Chebyshev fit with relative error < 1.2e-7 everywhere):
//   erfc(z) = t·exp(−z² − 1.26551223 + t·P(t)),  t = 1/(1 + z/2).
// The relative-error form keeps GELU accurate in the left tail, where x·Φ(x) is tiny.
// GELU(x) = x·e for x ≤ 0 and x − x·e for x > 0, with e = ½·erfc(|x|/√2).
// Measured over all 2^32 float bit patterns (a one-off sweep; tests/test_gemm.cpp
// VectorMath repeats it on a strided subset plus a dense grid):
//   max |erf_avx512(x)  − erf(x) in double|  = 3.8e-7  (near 0, where 1 − erfc cancels)
//   max |gelu_avx512(x) − GELU(x) in double| = 2.4e-7  (x ≈ 4.08)
// and NaN in gives NaN out for every NaN pattern. The AVX2 version measures the same.
#include <immintrin.h>

#include <cstdint>

// GCC 12 warns "__Y may be used uninitialized" inside its own _mm512_undefined_ps()
// (GCC bug 105593), at every call of max/roundscale/scalef; a false positive.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace imutext {

// exp(x) for x ≤ 0 (all that erfc needs); x below −104 gives 0, NaN gives a number
// (callers multiply by an operand that carries the NaN).
inline __m512 exp_nonpos_avx512(__m512 x) {
  x = _mm512_max_ps(x, _mm512_set1_ps(-104.f));
  const __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341f)),
                                        _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693145751953125f), x);  // ln2 hi
  r = _mm512_fnmadd_ps(n, _mm512_set1_ps(1.428606765330187e-06f), r);      // ln2 lo
  // Taylor to degree 7 on |r| ≤ ln2/2: truncation 7e-9 relative.
  __m512 p = _mm512_set1_ps(1.f / 5040.f);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f / 720.f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f / 120.f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f / 24.f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f / 6.f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(0.5f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.f));
  return _mm512_scalef_ps(p, n);  // p·2^n, gradual underflow handled by the hardware
}

// erfc(z) for z ≥ 0 (z = +inf gives 0, NaN gives NaN).
inline __m512 erfc_nonneg_avx512(__m512 z) {
  const __m512 one = _mm512_set1_ps(1.f);
  const __m512 t = _mm512_div_ps(one, _mm512_fmadd_ps(z, _mm512_set1_ps(0.5f), one));
  __m512 p = _mm512_set1_ps(0.17087277f);
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(-0.82215223f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(1.48851587f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(-1.13520398f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(0.27886807f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(-0.18628806f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(0.09678418f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(0.37409196f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(1.00002368f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(-1.26551223f));
  const __m512 arg = _mm512_fnmadd_ps(z, z, p);  // −z² − 1.2655… + t·P(t)
  return _mm512_mul_ps(t, exp_nonpos_avx512(arg));
}

inline __m512 erf_avx512(__m512 x) {
  const __m512 z = _mm512_abs_ps(x);
  const __m512 r = _mm512_sub_ps(_mm512_set1_ps(1.f), erfc_nonneg_avx512(z));
  // copy the sign of x (erf is odd; keeps −0 and NaN)
  const __m512i sign = _mm512_and_si512(_mm512_castps_si512(x), _mm512_set1_epi32(INT32_MIN));
  return _mm512_castsi512_ps(_mm512_or_si512(_mm512_castps_si512(r), sign));
}

// Exact-form GELU x·Φ(x) = ½x(1 + erf(x/√2)), as nn.GELU(); NaN → NaN, +inf → +inf,
// −inf → NaN (as the double formula −inf·0).
inline __m512 gelu_avx512(__m512 x) {
  const __m512 z = _mm512_mul_ps(_mm512_abs_ps(x), _mm512_set1_ps(0.70710678118654752f));
  const __m512 e = _mm512_mul_ps(_mm512_set1_ps(0.5f), erfc_nonneg_avx512(z));  // Φ(−|x|)
  const __m512 xe = _mm512_mul_ps(x, e);
  __m512 pos = _mm512_sub_ps(x, xe);  // x·(1 − e), rounded once
  pos = _mm512_mask_mov_ps(pos, _mm512_cmp_ps_mask(e, _mm512_setzero_ps(), _CMP_EQ_OQ), x);
  return _mm512_mask_mov_ps(xe, _mm512_cmp_ps_mask(x, _mm512_setzero_ps(), _CMP_GT_OQ), pos);
}

}  // namespace imutext

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
