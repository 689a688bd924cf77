#pragma once
// Templated bodies of the layernorm, softmax and activation families, on a register
// traits type V from kernels/vec.h. Included only by the per-ISA translation units
// (layernorm_avx512.cpp, softmax_avx2.cpp, …) and the families' .cpp (VecScalar).
// Tails are masked loads/stores; nothing allocates.
#include <cmath>
#include <limits>

#include "kernels/common/vec.h"

namespace imutext::vec {

// LayerNorm, two passes over each row in float: mean (two accumulators), then the
// centred variance Σ(x−mean)², then y = (x−mean)·inv·γ + β. x and y may alias.
template <class V>
void layernorm_t(const float* x, int rows, int dim, int ldx, const float* gamma, const float* beta,
                 float eps, float* y, int ldy) {
  using R = typename V::R;
  constexpr int W = V::W;
  for (int r = 0; r < rows; ++r) {
    const float* xr = x + static_cast<int64_t>(r) * ldx;
    float* yr = y + static_cast<int64_t>(r) * ldy;
    R s0 = V::zero(), s1 = V::zero();
    int i = 0;
    for (; i + 2 * W <= dim; i += 2 * W) {
      s0 = V::add(s0, V::load(xr + i));
      s1 = V::add(s1, V::load(xr + i + W));
    }
    for (; i + W <= dim; i += W) s0 = V::add(s0, V::load(xr + i));
    if (i < dim) s1 = V::add(s1, V::load_n(xr + i, dim - i));
    const float mean = V::hsum(V::add(s0, s1)) / static_cast<float>(dim);
    const R m = V::set1(mean);
    s0 = V::zero();
    s1 = V::zero();
    i = 0;
    for (; i + 2 * W <= dim; i += 2 * W) {
      const R d0 = V::sub(V::load(xr + i), m), d1 = V::sub(V::load(xr + i + W), m);
      s0 = V::fmadd(d0, d0, s0);
      s1 = V::fmadd(d1, d1, s1);
    }
    for (; i + W <= dim; i += W) {
      const R d0 = V::sub(V::load(xr + i), m);
      s0 = V::fmadd(d0, d0, s0);
    }
    if (i < dim) {
      const R d0 = V::sub(V::load_n(xr + i, dim - i, mean), m);  // pad lanes: 0
      s1 = V::fmadd(d0, d0, s1);
    }
    const float var = V::hsum(V::add(s0, s1)) / static_cast<float>(dim);
    const R inv = V::set1(1.f / std::sqrt(var + eps));
    i = 0;
    for (; i + W <= dim; i += W)
      V::store(yr + i, V::fmadd(V::mul(V::sub(V::load(xr + i), m), inv), V::load(gamma + i),
                                V::load(beta + i)));
    if (i < dim) {
      const int n = dim - i;
      V::store_n(yr + i,
                 V::fmadd(V::mul(V::sub(V::load_n(xr + i, n), m), inv), V::load_n(gamma + i, n),
                          V::load_n(beta + i, n)),
                 n);
    }
  }
}

// Softmax in place: pass 1 max, pass 2 e = exp(x − max) stored and summed, then a
// scale by 1/sum. −inf entries give exactly 0 (exp_softmax: also anything below e^−86
// of the max); all −inf → zeros.
template <class V>
void softmax_t(float* x, int n) {
  using R = typename V::R;
  constexpr int W = V::W;
  constexpr float kNegInf = -std::numeric_limits<float>::infinity();
  R m = V::set1(kNegInf);
  int i = 0;
  for (; i + W <= n; i += W) m = V::max(m, V::load(x + i));
  if (i < n) m = V::max(m, V::load_n(x + i, n - i, kNegInf));
  const float mx = V::hmax(m);
  if (mx == kNegInf) {
    for (int j = 0; j < n; ++j) x[j] = 0.f;
    return;
  }
  const R M = V::set1(mx);
  R s = V::zero();
  i = 0;
  for (; i + W <= n; i += W) {
    const R e = V::exp_softmax(V::sub(V::load(x + i), M));
    V::store(x + i, e);
    s = V::add(s, e);
  }
  if (i < n) {
    const R e = V::exp_softmax(V::sub(V::load_n(x + i, n - i, kNegInf), M));
    V::store_n(x + i, e, n - i);
    s = V::add(s, e);
  }
  const R inv = V::set1(1.f / V::hsum(s));
  i = 0;
  for (; i + W <= n; i += W) V::store(x + i, V::mul(V::load(x + i), inv));
  if (i < n) V::store_n(x + i, V::mul(V::load_n(x + i, n - i), inv), n - i);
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
  map_t<V>(x, x, n, [](typename V::R v) { return V::gelu(v); });
}
template <class V>
void erf_t(float* x, int n) {
  map_t<V>(x, x, n, [](typename V::R v) { return V::erf(v); });
}
template <class V>
void quick_gelu_t(float* x, int n) {
  map_t<V>(x, x, n, [](typename V::R v) { return V::quick_gelu(v); });
}
template <class V>
void softplus_floor_t(float* x, int n, float floor) {
  const typename V::R f = V::set1(floor);
  map_t<V>(x, x, n, [f](typename V::R v) { return V::softplus_floor(v, f); });
}
template <class V>
void exp_t(const float* x, float* y, int n) {
  map_t<V>(x, y, n, [](typename V::R v) { return V::exp(v); });
}

}  // namespace imutext::vec
