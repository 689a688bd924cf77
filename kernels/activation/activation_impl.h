#pragma once
// Templated bodies of the activation family on a register traits type V
// (kernels/common/vec.h), compiled once per ISA: activation_avx512.cpp,
// activation_avx2.cpp. (The scalar variant is the double-precision references.)
// GELU and erf are the vector ones of kernels/common/vmath.h (the GEMM epilogue's);
// softplus and quick_gelu are built here on its exp_v. Tails are masked loads/stores;
// nothing allocates.
#include "kernels/common/vec.h"
#include "kernels/common/vmath.h"

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // GCC bug 105593, see vmath.h
#endif

namespace imutext::vec {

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

// y[i] = f(x[i]); y may equal x.
template <class V, class F>
inline void map_t(const float* x, float* y, int n, F f) {
  constexpr int W = V::W;
  int i = 0;
  for (; i + W <= n; i += W) V::store(y + i, f(V::load(x + i)));
  if (i < n) V::store_n(y + i, f(V::load_n(x + i, n - i)), n - i);
}

template <class V>
void gelu_t(float* x, int n) {
  map_t<V>(x, x, n, [](typename V::R v) { return typename V::R(gelu_v<typename V::arch>(v)); });
}
template <class V>
void erf_t(float* x, int n) {
  map_t<V>(x, x, n, [](typename V::R v) { return typename V::R(erf_v<typename V::arch>(v)); });
}
template <class V>
void quick_gelu_t(float* x, int n) {
  map_t<V>(x, x, n, [](typename V::R v) { return typename V::R(quick_gelu_v<typename V::arch>(v)); });
}
template <class V>
void softplus_floor_t(float* x, int n, float floor) {
  const typename V::R f = V::set1(floor);
  map_t<V>(x, x, n, [f](typename V::R v) { return typename V::R(softplus_floor_v<typename V::arch>(v, f)); });
}
template <class V>
void exp_t(const float* x, float* y, int n) {
  map_t<V>(x, y, n, [](typename V::R v) { return V::exp(v); });
}

}  // namespace imutext::vec

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
