#pragma once
// Vector math shared by the kernel families, written once on xsimd 8.1 batches and
// compiled per ISA by the translation unit that instantiates it (fb<xsimd::avx512f> in
// *_avx512.cpp, fb<xsimd::fma3<xsimd::avx2>> in *_avx2.cpp, fb<xsimd::neon64> in
// *_neon.cpp, fb<xsimd::wasm128> in *_wasm.cpp: kernels/common/wasm_batch.h). xsimd
// batches convert to and from the native register (__m512, __m256, float32x4_t), so
// intrinsics code (the GEMM epilogue) calls these directly. Intrinsics only where xsimd
// 8.1 cannot: FMA on AVX-512 (its avx512f arch has no fma kernel and would emit
// mul+add, since -std=c++20 disables contraction) and scalef; on NEON64 the fused z −
// x·y (xsimd's fnma is mul then sub there) and round-to-nearest (xsimd's generic
// nearbyint is five instructions, frintn is one).
//
// exp: one Cody–Waite reduction x = n·ln2 + r, |r| ≤ ln2/2 (ln2 split in a 16-bit head,
// so n·ln2_hi is exact), and one degree-7 Taylor polynomial in Horner/FMA form
// (truncation 7e-9 relative), exp_reduced(). Two ways to multiply by 2^n around it:
//   exp_v         every x: clamped to [−104, 89] (exp(−104) rounds to 0), ·2^n rounding
//                 once in the denormal range, x > 88.72 → +inf, NaN → NaN; ≤ 2 ulp
//                 (asserted: tests/kernels/activation/test_activation.cpp ExpError). For exp, softplus,
//                 quick_gelu.
//   exp_nonpos_v  x ≤ 0 only, clamped at −87: 2^n is always a normal number, so the
//                 scale is one exponent-field multiply (AVX-512: one scalef) and no
//                 result is denormal (e^−87 ≈ 1.6e-38). NaN gives a number (callers
//                 carry the NaN by another operand). For erfc (GELU, erf) and softmax.
//
// erf goes through one erfc kernel for z ≥ 0 (Numerical Recipes' erfcc,
// Chebyshev fit with relative error < 1.2e-7 everywhere):
//   erfc(z) = t·exp(−z² − 1.26551223 + t·P(t)),  t = 1/(1 + z/2).
// The relative-error form keeps GELU accurate in the left tail, where x·Φ(x) is tiny.
// Clamping exp's argument at −87 changes erf by less than 1e-37. GELU has its own
// piecewise polynomial (gelu_v). Bounds asserted over a sweep of the floats in
// tests/kernels/activation/test_activation.cpp (ErfGeluDenseSweep): |erf − erf| ≤ 1e-6 and
// |GELU − GELU| ≤ 4e-7 absolute (the measured maxima are in bench/RESULTS.md).
#if defined(__x86_64__)
#include <immintrin.h>
#elif defined(__aarch64__)
#include <arm_neon.h>
#endif

#include <cstdint>
#include <type_traits>

#include <xsimd/xsimd.hpp>

#include "kernels/common/gelu_tables.h"
#if defined(__wasm_simd128__)
#include "kernels/common/wasm_batch.h"  // xsimd::wasm128: the batches xsimd 8.1 lacks
#elif defined(__wasm32__)
// The wasm build's units without SIMD128 (the scalar paths) instantiate none of the
// templates below, but their qualified calls must name something: xsimd 8.1 without an
// arch declares only its scalar functions. Declarations only, never defined.
namespace xsimd {
template <class... T>
void fnma(T...);
template <class B, class... T>
B bitwise_cast(T...);
template <class... T>
void to_int(T...);
template <class... T>
void to_float(T...);
template <class... T>
void select(T...);
}  // namespace xsimd
#endif

// GCC 12 warns "__Y may be used uninitialized" inside its own _mm512_undefined_ps()
// (GCC bug 105593), at every call of max/roundscale/scalef; a false positive.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace imutext::vec {

template <class A>
using fb = xsimd::batch<float, A>;
template <class A>
using ib = xsimd::batch<int32_t, A>;

// Fused multiply-adds x·y + z and z − x·y. xsimd 8.1 lacks them on AVX-512: intrinsics.
template <class A>
inline fb<A> fmadd(fb<A> x, fb<A> y, fb<A> z) {
  return xsimd::fma(x, y, z);
}
template <class A>
inline fb<A> fnmadd(fb<A> x, fb<A> y, fb<A> z) {
  return xsimd::fnma(x, y, z);
}
// x rounded to the nearest integer, ties to even (the default rounding mode).
template <class A>
inline fb<A> round_even(fb<A> x) {
  return xsimd::nearbyint(x);
}
// p·2^n for integral n with 2^n normal (n ∈ [−126, 127]): n in the exponent field.
template <class A>
inline fb<A> ldexp_normal(fb<A> p, fb<A> n) {
  return p * xsimd::bitwise_cast<fb<A>>((xsimd::to_int(n) + ib<A>(127)) << 23);
}
// p·2^n for integral n ∈ [−150, 129], p ∈ [0.7, 1.5]: as 2^(n/2)·2^(n−n/2), two normal
// scales, so a denormal result rounds once and a result past FLT_MAX is +inf.
template <class A>
inline fb<A> ldexp_full(fb<A> p, fb<A> n) {
  const ib<A> ni = xsimd::to_int(n);
  const ib<A> n1 = ni >> 1, n2 = ni - n1;  // each in [−75, 65]
  const fb<A> s1 = xsimd::bitwise_cast<fb<A>>((n1 + ib<A>(127)) << 23);
  const fb<A> s2 = xsimd::bitwise_cast<fb<A>>((n2 + ib<A>(127)) << 23);
  return (p * s1) * s2;
}
// x·y + z where two roundings are as good as one: the polynomial steps of
// exp_nonpos_v and erfc_nonneg_v, whose callers' bounds hold either way (the rounding
// errors are ≲ 1e-7 relative against ErfGeluDenseSweep's 1e-6 / 4e-7 absolute and
// softmax's tolerance). fmadd where the ISA has an FMA (the same instruction, the same
// bits); on wasm128, which has none and emulates the fused form in double at about 8×
// the cost, mul then add.
template <class A>
inline fb<A> fmadd_poly(fb<A> x, fb<A> y, fb<A> z) {
#if defined(__wasm_simd128__)
  if constexpr (std::is_same_v<A, xsimd::wasm128>) return x * y + z;
#endif
  return fmadd(x, y, z);
}
#if defined(__AVX512F__)
template <>
inline fb<xsimd::avx512f> fmadd<xsimd::avx512f>(fb<xsimd::avx512f> x, fb<xsimd::avx512f> y, fb<xsimd::avx512f> z) {
  return _mm512_fmadd_ps(x, y, z);
}
template <>
inline fb<xsimd::avx512f> fnmadd<xsimd::avx512f>(fb<xsimd::avx512f> x, fb<xsimd::avx512f> y, fb<xsimd::avx512f> z) {
  return _mm512_fnmadd_ps(x, y, z);
}
// scalef: p·2^n in one instruction, gradual underflow and overflow by the hardware.
template <>
inline fb<xsimd::avx512f> ldexp_normal<xsimd::avx512f>(fb<xsimd::avx512f> p, fb<xsimd::avx512f> n) {
  return _mm512_scalef_ps(p, n);
}
template <>
inline fb<xsimd::avx512f> ldexp_full<xsimd::avx512f>(fb<xsimd::avx512f> p, fb<xsimd::avx512f> n) {
  return _mm512_scalef_ps(p, n);
}
#endif
#if defined(__aarch64__)
template <>
inline fb<xsimd::neon64> fmadd<xsimd::neon64>(fb<xsimd::neon64> x, fb<xsimd::neon64> y, fb<xsimd::neon64> z) {
  return vfmaq_f32(z, x, y);
}
template <>
inline fb<xsimd::neon64> fnmadd<xsimd::neon64>(fb<xsimd::neon64> x, fb<xsimd::neon64> y, fb<xsimd::neon64> z) {
  return vfmsq_f32(z, x, y);
}
template <>
inline fb<xsimd::neon64> round_even<xsimd::neon64>(fb<xsimd::neon64> x) {
  return vrndnq_f32(x);
}
#endif

// e^r for the reduced r of x = n·ln2 + r (n returned): the one exp polynomial. kExact:
// every step fused (exp_v's 2-ulp bound); else the polynomial by fmadd_poly (exp_nonpos_v).
template <class A, bool kExact = true>
inline fb<A> exp_reduced(fb<A> x, fb<A>& n) {
  using B = fb<A>;
  const auto step = [](B a, B b, B c) { return kExact ? fmadd(a, b, c) : fmadd_poly(a, b, c); };
  n = round_even(x * B(1.44269504088896341f));
  B r = fmadd(n, B(-0.693145751953125f), x);  // exact: n has ≤ 8 bits, ln2_hi 16
  r = fmadd(n, B(-1.428606765330187e-06f), r);
  B p = B(1.f / 5040.f);
  p = step(p, r, B(1.f / 720.f));
  p = step(p, r, B(1.f / 120.f));
  p = step(p, r, B(1.f / 24.f));
  p = step(p, r, B(1.f / 6.f));
  p = step(p, r, B(0.5f));
  p = step(p, r, B(1.f));
  return step(p, r, B(1.f));
}

// exp(x) for all x (see the header comment).
template <class A>
inline fb<A> exp_v(fb<A> x) {
  using B = fb<A>;
  B n;
  const B p = exp_reduced(xsimd::min(xsimd::max(x, B(-104.f)), B(89.f)), n);
  return xsimd::select(!(x == x), x, ldexp_full(p, n));  // NaN (xsimd 8.1 isnan and != are ordered)
}

// exp(x) for x ≤ 0, clamped at −87 (see the header comment).
inline constexpr float kExpNonposMin = -87.f;
template <class A>
inline fb<A> exp_nonpos_v(fb<A> x) {
  using B = fb<A>;
  B n;
  const B p = exp_reduced<A, false>(xsimd::max(x, B(kExpNonposMin)), n);
  return ldexp_normal(p, n);
}

// exp of softmax arguments (x − row max ≤ 0): a weight below e^−86 ≈ 4e−38 (under 1e−37
// of the row's largest) is exactly 0 instead of a denormal. Why: every vector op
// producing a denormal costs a microcode assist (window attention's −inf padding and
// mask lanes went through the denormal range; bench/RESULTS.md). −inf → 0, NaN → NaN.
inline constexpr float kSoftmaxExpMin = -86.f;
template <class A>
inline fb<A> exp_softmax_v(fb<A> x) {
  using B = fb<A>;
  const B y = exp_nonpos_v(x);
  return xsimd::select(x < B(kSoftmaxExpMin), B(0.f), xsimd::select(x == x, y, x));
}

// erfc(z) for z ≥ 0 (z = +inf gives 0, NaN gives NaN).
template <class A>
inline fb<A> erfc_nonneg_v(fb<A> z) {
  using B = fb<A>;
  const B t = B(1.f) / fmadd(z, B(0.5f), B(1.f));
  B p = B(0.17087277f);
  p = fmadd_poly(p, t, B(-0.82215223f));
  p = fmadd_poly(p, t, B(1.48851587f));
  p = fmadd_poly(p, t, B(-1.13520398f));
  p = fmadd_poly(p, t, B(0.27886807f));
  p = fmadd_poly(p, t, B(-0.18628806f));
  p = fmadd_poly(p, t, B(0.09678418f));
  p = fmadd_poly(p, t, B(0.37409196f));
  p = fmadd_poly(p, t, B(1.00002368f));
  p = fmadd_poly(p, t, B(-1.26551223f));
  return t * exp_nonpos_v(fnmadd(z, z, p));  // exp(−z² − 1.2655… + t·P(t))
}

// erf(x): 1 − erfc(|x|) with the sign of x (keeps −0 and NaN).
template <class A>
inline fb<A> erf_v(fb<A> x) {
  using B = fb<A>;
  const B r = B(1.f) - erfc_nonneg_v(xsimd::abs(x));
  return r | (x & B(-0.f));
}

// Coefficient row `row` (one float per segment, one segment per lane) at each lane's
// segment s ∈ [0, lanes): one lane permute.
template <class A>
inline fb<A> lane_lookup(const float* row, ib<A> s);
#if defined(__AVX512F__)
template <>
inline fb<xsimd::avx512f> lane_lookup<xsimd::avx512f>(const float* row, ib<xsimd::avx512f> s) {
  return _mm512_permutexvar_ps(s, _mm512_loadu_ps(row));
}
#endif
#if defined(__AVX2__)
template <>
inline fb<xsimd::fma3<xsimd::avx2>> lane_lookup<xsimd::fma3<xsimd::avx2>>(const float* row,
                                                                          ib<xsimd::fma3<xsimd::avx2>> s) {
  return _mm256_permutevar8x32_ps(_mm256_loadu_ps(row), s);
}
#endif

// Exact-form GELU x·Φ(x) = ½x(1 + erf(x/√2)), as nn.GELU(), from e = Φ(−|x|) as a
// piecewise polynomial (kernels/common/gelu_tables.h, tools/gen_gelu_tables.py): one
// segment per lane, so each coefficient is one lane permute, then Horner; no division
// and no exp, which the erfc form above costs (≈ 40 → ≈ 12 cycles per 16 outputs in the
// GEMM epilogue, bench/RESULTS.md). e = 0 past 5.5 (|x|·Φ(−5.5) = 1.04e-7). GELU =
// x − x·e for x > 0, x·e for x ≤ 0. |GELU − GELU(double)| ≤ 4e-7 over the floats
// (ErfGeluDenseSweep; the measured maximum is the output's own rounding, 2.4e-7).
// NaN → NaN, +inf → +inf, −inf → NaN (as the double formula −inf·0).
// The erfc form, e = ½·erfc(|x|/√2) through erfc_nonneg_v: for vector widths without a
// lane-permute table (NEON's 4 lanes); max error 2.4e-7 (ErfGeluDenseSweep).
template <class A>
inline fb<A> gelu_erfc_v(fb<A> x) {
  using B = fb<A>;
  const B e = B(0.5f) * erfc_nonneg_v(xsimd::abs(x) * B(0.70710678118654752f));  // Φ(−|x|)
  const B xe = x * e;
  const B pos = xsimd::select(e == B(0.f), x, x - xe);  // x·(1 − e), rounded once
  return xsimd::select(x > B(0.f), pos, xe);
}

template <class A>
inline fb<A> gelu_v(fb<A> x) {
  using B = fb<A>;
  using I = ib<A>;
  constexpr int kLanes = static_cast<int>(B::size);
  if constexpr (kLanes != 16 && kLanes != 8) {
    return gelu_erfc_v(x);
  } else {
    constexpr int kDeg = kLanes == 16 ? 5 : 7;
    const auto& table = []() -> const float(&)[kDeg + 1][kLanes] {
      if constexpr (kLanes == 16)
        return kGelu16_5;
      else
        return kGelu8_7;
    }();
    constexpr float w = kGeluMax / kLanes;
    const B a = xsimd::abs(x);
    // segment; NaN and huge |x| convert to INT_MIN, then e is 0 by the select below
    const I s = xsimd::min(xsimd::to_int(a * B(1.f / w)), I(kLanes - 1));
    const B t = fnmadd(xsimd::to_float(s), B(w), a);
    B p = lane_lookup<A>(table[kDeg], s);
    for (int k = kDeg - 1; k >= 0; --k) p = fmadd(p, t, lane_lookup<A>(table[k], s));
    const B e = xsimd::select(a < B(kGeluMax), p, B(0.f));
    const B xe = x * e;
    const B pos = xsimd::select(e == B(0.f), x, x - xe);  // x·(1 − e), rounded once; +inf stays +inf
    return xsimd::select(x > B(0.f), pos, xe);
  }
}

}  // namespace imutext::vec

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
