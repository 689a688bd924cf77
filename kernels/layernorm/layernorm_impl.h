#pragma once
// Templated body of the layernorm family on a register traits type V
// (kernels/common/vec.h). Included only by layernorm_avx512.cpp, layernorm_avx2.cpp and
// layernorm.cpp (VecScalar). Tails are masked loads/stores; nothing allocates.
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "kernels/common/vec.h"

namespace imutext::vec {

// Rows of exactly W floats (the sensor tokens: c = 16 on AVX-512), W rows at a time with
// the rows in the lanes (V::transpose_rows): mean, variance and scale become plain vector
// ops over the W columns, where a row at a time costs two horizontal reductions and a
// scalar sqrt and division per row (bench/RESULTS.md). The same two passes per row; each
// lane is one row whatever rows share its block, so a row's bits do not depend on the
// thread split (a tail block repeats its last row in the unused lanes).
template <class V>
void layernorm_rows_in_lanes(const float* x, int rows, int ldx, const float* gamma, const float* beta, float eps,
                             float* y, int ldy) {
  using R = typename V::R;
  using B = xsimd::batch<float, typename V::arch>;
  constexpr int W = V::W;
  alignas(64) float cols[W * W], out[W * W];
  alignas(64) int32_t off[W], off_t[W];
  for (int l = 0; l < W; ++l) off_t[l] = l * W;
  for (int r0 = 0; r0 < rows; r0 += W) {
    const int n = std::min(W, rows - r0);
    for (int l = 0; l < W; ++l) off[l] = std::min(l, n - 1) * ldx;
    V::transpose_rows(x + static_cast<int64_t>(r0) * ldx, off, W, cols);  // cols[d·W + l] = x[r0 + l, d]
    R s = V::load(cols);
    for (int d = 1; d < W; ++d) s = V::add(s, V::load(cols + d * W));
    const R m = R(B(s) / B(static_cast<float>(W)));
    R v = V::zero();
    for (int d = 0; d < W; ++d) {
      const R c = V::sub(V::load(cols + d * W), m);
      v = V::fmadd(c, c, v);
    }
    const R inv = R(B(1.f) / xsimd::sqrt(B(v) / B(static_cast<float>(W)) + B(eps)));
    for (int d = 0; d < W; ++d)
      V::store(cols + d * W,
               V::fmadd(V::mul(V::sub(V::load(cols + d * W), m), inv), V::set1(gamma[d]), V::set1(beta[d])));
    V::transpose_rows(cols, off_t, W, out);  // back: out[l·W + d] = y[r0 + l, d]
    for (int l = 0; l < n; ++l) V::store(y + static_cast<int64_t>(r0 + l) * ldy, V::load(out + l * W));
  }
}

// LayerNorm, two passes over each row in float: mean (two accumulators), then the
// centred variance Σ(x−mean)², then y = (x−mean)·inv·γ + β. x and y may alias.
template <class V>
void layernorm_t(const float* x, int rows, int dim, int ldx, const float* gamma, const float* beta, float eps, float* y,
                 int ldy) {
  using R = typename V::R;
  constexpr int W = V::W;
  if constexpr (requires(const int32_t* o, float* f) { V::transpose_rows(x, o, W, f); })
    if (dim == W) return layernorm_rows_in_lanes<V>(x, rows, ldx, gamma, beta, eps, y, ldy);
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
