#pragma once
// Templated body of the layernorm family on a register traits type V
// (kernels/common/vec.h). Included only by layernorm_avx512.cpp, layernorm_avx2.cpp and
// layernorm.cpp (VecScalar). Tails are masked loads/stores; nothing allocates.
#include <cmath>
#include <cstdint>

#include "kernels/common/vec.h"

namespace imutext::vec {

// LayerNorm, two passes over each row in float: mean (two accumulators), then the
// centred variance Σ(x−mean)², then y = (x−mean)·inv·γ + β. x and y may alias.
template <class V>
void layernorm_t(const float* x, int rows, int dim, int ldx, const float* gamma, const float* beta, float eps, float* y,
                 int ldy) {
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
      V::store(yr + i, V::fmadd(V::mul(V::sub(V::load(xr + i), m), inv), V::load(gamma + i), V::load(beta + i)));
    if (i < dim) {
      const int n = dim - i;
      V::store_n(
          yr + i,
          V::fmadd(V::mul(V::sub(V::load_n(xr + i, n), m), inv), V::load_n(gamma + i, n), V::load_n(beta + i, n)), n);
    }
  }
}

}  // namespace imutext::vec
