#pragma once
// xsimd batches for WebAssembly SIMD128 (the *_wasm.cpp units of the Emscripten build).
// Debian's xsimd 8.1 has no wasm backend, so this header gives it one arch tag,
// xsimd::wasm128, and specialises batch<float>, batch<int32_t> and batch_bool<float> on
// it with exactly the operations kernels/common/vmath.h and the families' *_impl.h use,
// on wasm_simd128.h intrinsics. The vector math is then the same source on every ISA.
// Included by vmath.h only when compiling with -msimd128.
//
// Semantics kept from the x86 forms the code was written against:
//   min(a, b), max(a, b)  as minps/maxps: a < b ? a : b, a > b ? a : b (wasm's pmin/pmax
//                         with the operands swapped; f32x4.min/max would propagate NaN)
//   fma, fnma             fused: SIMD128 has no FMA, and the vector math relies on a
//                         fused rounding (Cody–Waite reduction, QuickGELU's error term),
//                         so the product is formed exactly in double (24 + 24 bits < 53)
//                         and the sum rounded to double and then to float. The GEMM tiles
//                         and the register traits' fmadd use mul + add instead (speed).
//   to_int                truncation, saturating (NaN → 0, where cvttps gives INT_MIN:
//                         no caller reaches it with NaN on 4 lanes, see gelu_v)
#include <cstddef>
#include <cstdint>

#include <wasm_simd128.h>
#include <xsimd/xsimd.hpp>

namespace xsimd {

struct wasm128 {
  static constexpr const char* name() { return "wasm128"; }
  static constexpr std::size_t alignment() { return 16; }
};

template <>
class batch_bool<float, wasm128> {
 public:
  batch_bool() = default;
  batch_bool(v128_t m) : m_(m) {}
  operator v128_t() const { return m_; }
  friend batch_bool operator!(batch_bool a) { return wasm_v128_not(a.m_); }
  friend batch_bool operator&(batch_bool a, batch_bool b) { return wasm_v128_and(a.m_, b.m_); }
  friend batch_bool operator|(batch_bool a, batch_bool b) { return wasm_v128_or(a.m_, b.m_); }

 private:
  v128_t m_;
};

template <>
class batch<int32_t, wasm128> {
 public:
  static constexpr std::size_t size = 4;
  batch() = default;
  batch(v128_t v) : v_(v) {}
  batch(int32_t i) : v_(wasm_i32x4_splat(i)) {}
  operator v128_t() const { return v_; }
  friend batch operator+(batch a, batch b) { return wasm_i32x4_add(a.v_, b.v_); }
  friend batch operator-(batch a, batch b) { return wasm_i32x4_sub(a.v_, b.v_); }
  friend batch operator<<(batch a, int s) { return wasm_i32x4_shl(a.v_, s); }
  friend batch operator>>(batch a, int s) { return wasm_i32x4_shr(a.v_, s); }  // arithmetic, as srai

 private:
  v128_t v_;
};

template <>
class batch<float, wasm128> {
 public:
  static constexpr std::size_t size = 4;
  batch() = default;
  batch(v128_t v) : v_(v) {}
  batch(float f) : v_(wasm_f32x4_splat(f)) {}
  operator v128_t() const { return v_; }
  friend batch operator+(batch a, batch b) { return wasm_f32x4_add(a.v_, b.v_); }
  friend batch operator-(batch a, batch b) { return wasm_f32x4_sub(a.v_, b.v_); }
  friend batch operator*(batch a, batch b) { return wasm_f32x4_mul(a.v_, b.v_); }
  friend batch operator/(batch a, batch b) { return wasm_f32x4_div(a.v_, b.v_); }
  friend batch operator-(batch a) { return wasm_f32x4_neg(a.v_); }
  friend batch operator&(batch a, batch b) { return wasm_v128_and(a.v_, b.v_); }
  friend batch operator|(batch a, batch b) { return wasm_v128_or(a.v_, b.v_); }
  using bb = batch_bool<float, wasm128>;
  friend bb operator==(batch a, batch b) { return wasm_f32x4_eq(a.v_, b.v_); }
  friend bb operator!=(batch a, batch b) { return wasm_f32x4_ne(a.v_, b.v_); }
  friend bb operator<(batch a, batch b) { return wasm_f32x4_lt(a.v_, b.v_); }
  friend bb operator<=(batch a, batch b) { return wasm_f32x4_le(a.v_, b.v_); }
  friend bb operator>(batch a, batch b) { return wasm_f32x4_gt(a.v_, b.v_); }
  friend bb operator>=(batch a, batch b) { return wasm_f32x4_ge(a.v_, b.v_); }

 private:
  v128_t v_;
};

using wasm_f = batch<float, wasm128>;
using wasm_i = batch<int32_t, wasm128>;

inline wasm_f select(batch_bool<float, wasm128> c, wasm_f t, wasm_f f) { return wasm_v128_bitselect(t, f, c); }
inline wasm_f min(wasm_f a, wasm_f b) { return wasm_f32x4_pmin(b, a); }
inline wasm_f max(wasm_f a, wasm_f b) { return wasm_f32x4_pmax(b, a); }
inline wasm_i min(wasm_i a, wasm_i b) { return wasm_i32x4_min(a, b); }
inline wasm_i max(wasm_i a, wasm_i b) { return wasm_i32x4_max(a, b); }
inline wasm_f abs(wasm_f a) { return wasm_f32x4_abs(a); }
inline wasm_f sqrt(wasm_f a) { return wasm_f32x4_sqrt(a); }
inline wasm_f nearbyint(wasm_f a) { return wasm_f32x4_nearest(a); }  // ties to even
inline wasm_i to_int(wasm_f a) { return wasm_i32x4_trunc_sat_f32x4(a); }
inline wasm_f to_float(wasm_i a) { return wasm_f32x4_convert_i32x4(a); }
template <class B>
inline B bitwise_cast(wasm_i a) {
  return B(static_cast<v128_t>(a));
}
template <class B>
inline B bitwise_cast(wasm_f a) {
  return B(static_cast<v128_t>(a));
}
// x·y + z rounded once to float, up to a double rounding (see the header comment).
inline wasm_f fma(wasm_f x, wasm_f y, wasm_f z) {
  const v128_t xh = wasm_i32x4_shuffle(x, x, 2, 3, 0, 1), yh = wasm_i32x4_shuffle(y, y, 2, 3, 0, 1);
  const v128_t zh = wasm_i32x4_shuffle(z, z, 2, 3, 0, 1);
  const v128_t lo = wasm_f64x2_add(wasm_f64x2_mul(wasm_f64x2_promote_low_f32x4(x), wasm_f64x2_promote_low_f32x4(y)),
                                   wasm_f64x2_promote_low_f32x4(z));
  const v128_t hi = wasm_f64x2_add(wasm_f64x2_mul(wasm_f64x2_promote_low_f32x4(xh), wasm_f64x2_promote_low_f32x4(yh)),
                                   wasm_f64x2_promote_low_f32x4(zh));
  return wasm_i32x4_shuffle(wasm_f32x4_demote_f64x2_zero(lo), wasm_f32x4_demote_f64x2_zero(hi), 0, 1, 4, 5);
}
inline wasm_f fnma(wasm_f x, wasm_f y, wasm_f z) { return fma(-x, y, z); }  // z − x·y

}  // namespace xsimd
