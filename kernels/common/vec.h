#pragma once
// Register traits and vector math shared by the element-wise and attention families
// (layernorm, softmax, activation, attention). Each family's kernels are templates on
// a traits type V (VecAvx512, VecAvx2, VecScalar) and compiled once per ISA in its own
// translation unit (*_avx512.cpp with -mavx512*, *_avx2.cpp with the x86-64-v3
// baseline, the scalar one in the family's .cpp): one source, one truth per family.
//
// Element-wise math (exp, log1p, softplus, quick_gelu) is written once on xsimd 8.1
// batches. Intrinsics only where xsimd 8.1 cannot: FMA on AVX-512 (its avx512f arch
// has no fma kernel and would emit mul+add, since -std=c++20 disables contraction),
// masked tail loads/stores, horizontal reductions and gathers.
//
// Vector exp (exp_v): Cody–Waite reduction x = n·ln2 + r, |r| ≤ ln2/2 (ln2 split in a
// 16-bit head, so n·ln2_hi is exact), degree-7 Taylor polynomial in Horner/FMA form
// (truncation 6e-9 relative), then ·2^n built in the exponent field as 2^(n/2)·2^(n−n/2)
// so that results in the denormal range round once and x > 88.72 overflows to +inf.
// x is clamped to [−104, 89] (exp(−104) rounds to 0); NaN passes through. Measured max
// relative error over every 97th float bit pattern in the normal range and a dense grid
// on [−104, 89]: see tests/test_activation.cpp (ExpError), ≈ 1.5 ulp.
#include <immintrin.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <xsimd/xsimd.hpp>

#if defined(__AVX512F__)
#include "kernels/common/vmath_avx512.h"
#endif
#include "kernels/common/vmath_avx2.h"
#include "kernels/activation/activation.h"

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // GCC bug 105593, see activation_avx512.h
#endif

namespace imutext::vec {

template <class A>
using fb = xsimd::batch<float, A>;
template <class A>
using ib = xsimd::batch<int32_t, A>;

// Fused multiply-add x·y + z. xsimd 8.1 lacks an AVX-512 fma: intrinsic there.
template <class A>
inline fb<A> fmadd(fb<A> x, fb<A> y, fb<A> z) {
  return xsimd::fma(x, y, z);
}
#if defined(__AVX512F__)
template <>
inline fb<xsimd::avx512f> fmadd<xsimd::avx512f>(fb<xsimd::avx512f> x, fb<xsimd::avx512f> y,
                                                 fb<xsimd::avx512f> z) {
  return _mm512_fmadd_ps(x, y, z);
}
#endif

// exp(x) for all x (see the header comment).
template <class A>
inline fb<A> exp_v(fb<A> x) {
  using B = fb<A>;
  const B xc = xsimd::min(xsimd::max(x, B(-104.f)), B(89.f));
  const B n = xsimd::nearbyint(xc * B(1.44269504088896341f));
  B r = fmadd(n, B(-0.693145751953125f), xc);  // exact: n has ≤ 8 bits, ln2_hi 16
  r = fmadd(n, B(-1.428606765330187e-06f), r);
  B p = B(1.f / 5040.f);
  p = fmadd(p, r, B(1.f / 720.f));
  p = fmadd(p, r, B(1.f / 120.f));
  p = fmadd(p, r, B(1.f / 24.f));
  p = fmadd(p, r, B(1.f / 6.f));
  p = fmadd(p, r, B(0.5f));
  p = fmadd(p, r, B(1.f));
  p = fmadd(p, r, B(1.f));
  const ib<A> ni = xsimd::to_int(n);  // n ∈ [−150, 129]
  const ib<A> n1 = ni >> 1, n2 = ni - n1;  // each in [−75, 65]: normal scales
  const B s1 = xsimd::bitwise_cast<B>((n1 + ib<A>(127)) << 23);
  const B s2 = xsimd::bitwise_cast<B>((n2 + ib<A>(127)) << 23);
  const B y = (p * s1) * s2;
  return xsimd::select(!(x == x), x, y);  // NaN (xsimd 8.1 isnan and != are ordered compares)
}

// exp of softmax arguments (x − row max ≤ 0): a weight below e^−86 ≈ 4e−38 (under 1e−37
// of the row's largest) is exactly 0 instead of a denormal, and the polynomial never
// sees an argument whose result would be denormal. Why: every vector op producing a
// denormal costs a microcode assist (measured on an Intel Xeon: window attention,
// whose −inf padding and mask lanes all went through exp_v's denormal range, ran
// 1.7–2× slower).
// −inf → 0, NaN → NaN.
inline constexpr float kSoftmaxExpMin = -86.f;
template <class A>
inline fb<A> exp_softmax_v(fb<A> x) {
  using B = fb<A>;
  const B y = exp_v(xsimd::max(x, B(kSoftmaxExpMin)));
  return xsimd::select(x < B(kSoftmaxExpMin), B(0.f), xsimd::select(x == x, y, x));
}

// log1p(e) for e ∈ [0, 1] as 2·atanh(s), s = e/(2+e) ∈ [0, 1/3]: odd series in s to
// s^15 (next term < 1.4e-8 relative). Relative error ≈ 2 ulp, no cancellation at e → 0.
template <class A>
inline fb<A> log1p_unit(fb<A> e) {
  using B = fb<A>;
  const B s = e / (B(2.f) + e);
  const B z = s * s;
  B p = B(1.f / 15.f);
  p = fmadd(p, z, B(1.f / 13.f));
  p = fmadd(p, z, B(1.f / 11.f));
  p = fmadd(p, z, B(1.f / 9.f));
  p = fmadd(p, z, B(1.f / 7.f));
  p = fmadd(p, z, B(1.f / 5.f));
  p = fmadd(p, z, B(1.f / 3.f));
  const B s2 = s + s;
  return fmadd(s2 * z, p, s2);  // 2s + 2s·z·p
}

// F.softplus (beta 1, threshold 20) + floor: x + floor for x > 20, else
// max(x, 0) + log1p(exp(−|x|)) + floor. NaN passes through.
template <class A>
inline fb<A> softplus_floor_v(fb<A> x, fb<A> floor) {
  using B = fb<A>;
  const B e = exp_v(-xsimd::abs(x));
  const B sp = xsimd::max(x, B(0.f)) + log1p_unit(e);
  const B y = xsimd::select(x > B(20.f), x, sp) + floor;
  return xsimd::select(!(x == x), x, y);  // NaN (xsimd 8.1 isnan and != are ordered compares)
}

// QuickGELU x·sigmoid(1.702x) with e = exp(−1.702|x|) ≤ 1 (no overflow):
// x/(1+e) for x ≥ 0, x·e/(1+e) for x < 0. −inf → NaN, as the double formula.
// The argument 1.702·|x| is carried as t + δ (1.702 split in two floats, the product's
// rounding error recovered by an FMA) and exp(−t−δ) = exp(−t)·(1 − δ): rounding the
// argument alone would cost |t|·2^-24 relative (5e-7 at x = −4.7).
template <class A>
inline fb<A> quick_gelu_v(fb<A> x) {
  using B = fb<A>;
  const B a = xsimd::min(xsimd::abs(x), B(100.f));  // exp(−170) = 0; keeps t finite
  const B c_hi(1.702f), c_lo(static_cast<float>(1.702 - static_cast<double>(1.702f)));
  const B t = c_hi * a;
  const B dt = fmadd(c_lo, a, fmadd(c_hi, a, -t));
  const B e0 = exp_v(-t);
  const B e = fmadd(e0, -dt, e0);
  const B num = xsimd::select(x < B(0.f), x * e, x);
  return num / (B(1.f) + e);
}

// ---------------------------------------------------------------------------------
// Register traits. R is the native register (xsimd batches convert to and from it).
#if defined(__AVX512F__)
struct VecAvx512 {
  using R = __m512;
  using arch = xsimd::avx512f;
  static constexpr int W = 16;
  static constexpr const char* name = "avx512";
  static R zero() { return _mm512_setzero_ps(); }
  static R set1(float f) { return _mm512_set1_ps(f); }
  static R load(const float* p) { return _mm512_loadu_ps(p); }
  static void store(float* p, R v) { _mm512_storeu_ps(p, v); }
  static __mmask16 mask(int n) { return static_cast<__mmask16>((1u << n) - 1u); }
  // Lanes [0, n) from p, the others `fill`; n ≤ W. Masked (no fault past the end).
  static R load_n(const float* p, int n, float fill = 0.f) {
    return _mm512_mask_loadu_ps(_mm512_set1_ps(fill), mask(n), p);
  }
  static void store_n(float* p, R v, int n) { _mm512_mask_storeu_ps(p, mask(n), v); }
  static R add(R a, R b) { return _mm512_add_ps(a, b); }
  static R sub(R a, R b) { return _mm512_sub_ps(a, b); }
  static R mul(R a, R b) { return _mm512_mul_ps(a, b); }
  static R max(R a, R b) { return _mm512_max_ps(a, b); }
  static R fmadd(R a, R b, R c) { return _mm512_fmadd_ps(a, b, c); }
  // c + p·b, or c itself when p == 0 (so 0·Inf adds nothing); branch-free by mask.
  static R fmadd_nz(float p, R b, R c) {
    return _mm512_mask3_fmadd_ps(_mm512_set1_ps(p), b, c, static_cast<__mmask16>(-(p != 0.f)));
  }
  static float hsum(R v) { return _mm512_reduce_add_ps(v); }
  static float hmax(R v) { return _mm512_reduce_max_ps(v); }
  // base[idx[l]] for every lane.
  static R gather(const float* base, const int32_t* idx) {
    return _mm512_i32gather_ps(_mm512_loadu_si512(idx), base, 4);
  }
  static R exp(R x) { return exp_v<arch>(x); }
  static R exp_softmax(R x) { return exp_softmax_v<arch>(x); }
  static R gelu(R x) { return gelu_avx512(x); }
  static R erf(R x) { return erf_avx512(x); }
  static R quick_gelu(R x) { return quick_gelu_v<arch>(x); }
  static R softplus_floor(R x, R f) { return softplus_floor_v<arch>(x, f); }
};
#endif

struct VecAvx2 {
  using R = __m256;
  using arch = xsimd::fma3<xsimd::avx2>;
  static constexpr int W = 8;
  static constexpr const char* name = "avx2";
  static R zero() { return _mm256_setzero_ps(); }
  static R set1(float f) { return _mm256_set1_ps(f); }
  static R load(const float* p) { return _mm256_loadu_ps(p); }
  static void store(float* p, R v) { _mm256_storeu_ps(p, v); }
  static __m256i mask(int n) {
    return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  }
  static R load_n(const float* p, int n, float fill = 0.f) {
    const __m256i m = mask(n);
    return _mm256_blendv_ps(_mm256_set1_ps(fill), _mm256_maskload_ps(p, m), _mm256_castsi256_ps(m));
  }
  static void store_n(float* p, R v, int n) { _mm256_maskstore_ps(p, mask(n), v); }
  static R add(R a, R b) { return _mm256_add_ps(a, b); }
  static R sub(R a, R b) { return _mm256_sub_ps(a, b); }
  static R mul(R a, R b) { return _mm256_mul_ps(a, b); }
  static R max(R a, R b) { return _mm256_max_ps(a, b); }
  static R fmadd(R a, R b, R c) { return _mm256_fmadd_ps(a, b, c); }
  // c + p·b, or c itself when p == 0 (so 0·Inf adds nothing).
  static R fmadd_nz(float p, R b, R c) { return p != 0.f ? _mm256_fmadd_ps(_mm256_set1_ps(p), b, c) : c; }
  static float hsum(R v) {
    __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    s = _mm_add_ss(s, _mm_movehdup_ps(s));
    return _mm_cvtss_f32(s);
  }
  static float hmax(R v) {
    __m128 s = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    s = _mm_max_ps(s, _mm_movehl_ps(s, s));
    s = _mm_max_ss(s, _mm_movehdup_ps(s));
    return _mm_cvtss_f32(s);
  }
  static R gather(const float* base, const int32_t* idx) {
    return _mm256_i32gather_ps(base, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(idx)), 4);
  }
  static R exp(R x) { return exp_v<arch>(x); }
  static R exp_softmax(R x) { return exp_softmax_v<arch>(x); }
  static R gelu(R x) { return gelu_avx2(x); }
  static R erf(R x) { return erf_avx2(x); }
  static R quick_gelu(R x) { return quick_gelu_v<arch>(x); }
  static R softplus_floor(R x, R f) { return softplus_floor_v<arch>(x, f); }
};

// One lane, plain C++ on float (std:: math in double for the transcendental parts, as
// the references): the portable path of the templated families.
struct VecScalar {
  using R = float;
  static constexpr int W = 1;
  static constexpr const char* name = "scalar";
  static R zero() { return 0.f; }
  static R set1(float f) { return f; }
  static R load(const float* p) { return *p; }
  static void store(float* p, R v) { *p = v; }
  static R load_n(const float* p, int n, float fill = 0.f) { return n > 0 ? *p : fill; }
  static void store_n(float* p, R v, int n) {
    if (n > 0) *p = v;
  }
  static R add(R a, R b) { return a + b; }
  static R sub(R a, R b) { return a - b; }
  static R mul(R a, R b) { return a * b; }
  static R max(R a, R b) { return a > b ? a : b; }
  static R fmadd(R a, R b, R c) { return std::fma(a, b, c); }
  static R fmadd_nz(float p, R b, R c) { return p != 0.f ? std::fma(p, b, c) : c; }
  static float hsum(R v) { return v; }
  static float hmax(R v) { return v; }
  static R gather(const float* base, const int32_t* idx) { return base[idx[0]]; }
  static R exp(R x) { return static_cast<float>(std::exp(static_cast<double>(x))); }
  static R exp_softmax(R x) { return x < kSoftmaxExpMin ? 0.f : exp(x); }
  static R gelu(R x) { return gelu_ref(x); }
  static R quick_gelu(R x) { return quick_gelu_ref(x); }
  static R softplus_floor(R x, R f) { return softplus_ref(x) + f; }
};

}  // namespace imutext::vec

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
