#pragma once
// Templated bodies of the softmax family on a register traits type V
// (kernels/common/vec.h): the row kernel softmax_rows (also the softmax of window,
// self- and cross-attention, kernels/attention/attention_impl.h) and softmax_t on top
// of it. Included by softmax_avx512.cpp, softmax_avx2.cpp, softmax.cpp (VecScalar) and
// attention_impl.h. Tails are masked loads/stores; nothing allocates.
#include <cstdint>
#include <limits>

#include "kernels/common/vec.h"

namespace imutext::vec {

// The first two passes of a softmax over NR rows at once, on vectors the caller hands
// out: get(r, i) is vector i of row r (i < nv full ones, then i = nv the tail, its lanes
// past the row −inf, when `tail`), put(r, i, e) takes its e. Pass 1 the row max, pass 2
// e = exp(x − max), summed in i order; the rows are interleaved so that their
// dependency chains overlap. inv[r] = 1/Σe, the scale the caller applies (softmax_t
// stores it, attention folds it into P·V). −inf entries give exactly 0 (exp_softmax:
// also anything below e^−86 of the max); a row of only −inf becomes zeros with inv = 0,
// not NaN. softmax_rows runs it on memory, attention's single-chunk path on logits in
// registers: one order of operations, so both give the same bits.
template <class V, int NR, class Get, class Put>
inline void softmax_passes(int nv, bool tail, Get&& get, Put&& put, float* inv) {
  using R = typename V::R;
  constexpr float kNegInf = -std::numeric_limits<float>::infinity();
  const int nall = nv + (tail ? 1 : 0);
  R m[NR], M[NR], s[NR];
  for (int r = 0; r < NR; ++r) m[r] = V::set1(kNegInf), s[r] = V::zero();
  for (int i = 0; i < nall; ++i)
    for (int r = 0; r < NR; ++r) m[r] = V::max(m[r], get(r, i));
  bool none[NR];  // every entry excluded
  for (int r = 0; r < NR; ++r) {
    const float mx = V::hmax(m[r]);
    none[r] = mx == kNegInf;
    M[r] = V::set1(none[r] ? 0.f : mx);  // exp(−inf − 0) = 0: the row becomes zeros
  }
  for (int i = 0; i < nall; ++i)
    for (int r = 0; r < NR; ++r) {
      const R e = V::exp_softmax(V::sub(get(r, i), M[r]));
      put(r, i, e);
      s[r] = V::add(s[r], e);
    }
  for (int r = 0; r < NR; ++r) inv[r] = none[r] ? 0.f : 1.f / V::hsum(s[r]);
}

// softmax_passes on NR rows in memory (row r at x + r·ld, n entries each), e stored in
// place.
template <class V, int NR>
inline void softmax_rows(float* x, int64_t ld, int n, float* inv) {
  using R = typename V::R;
  constexpr int W = V::W;
  constexpr float kNegInf = -std::numeric_limits<float>::infinity();
  const int tail = n % W, nv = n / W;
  softmax_passes<V, NR>(
      nv, tail != 0,
      [&](int r, int i) {
        const float* p = x + r * ld + i * W;
        return i < nv ? V::load(p) : V::load_n(p, tail, kNegInf);
      },
      [&](int r, int i, R e) {
        float* p = x + r * ld + i * W;
        if (i < nv)
          V::store(p, e);
        else
          V::store_n(p, e, tail);
      },
      inv);
}

// Softmax of one row in place: softmax_rows, then a scale by 1/sum. All −inf → zeros.
template <class V>
void softmax_t(float* x, int n) {
  constexpr int W = V::W;
  float inv;
  softmax_rows<V, 1>(x, 0, n, &inv);
  const typename V::R s = V::set1(inv);
  int i = 0;
  for (; i + W <= n; i += W) V::store(x + i, V::mul(V::load(x + i), s));
  if (i < n) V::store_n(x + i, V::mul(V::load_n(x + i, n - i), s), n - i);
}

}  // namespace imutext::vec
