#pragma once
// Ops split across an OpenMP team, shared by every planned graph (the window Session,
// the CLIP tower). Each thread calls the op with its (tid, nt) and does its static
// share; the caller places the barriers.
#include <algorithm>
#include <cstddef>

#include "kernels/gemm/gemm.h"
#include "kernels/layernorm/layernorm.h"

namespace imutext::team {

constexpr float kLnEps = 1e-5f;
constexpr size_t kAlign = 16;  // floats: 64 bytes

inline size_t round_up(size_t n) { return (n + kAlign - 1) / kAlign * kAlign; }

// Thread tid's contiguous share of n items.
struct Range {
  int b, e;
  bool empty() const { return b >= e; }
};
inline Range share(int n, int tid, int nt) {
  const int q = n / nt, r = n % nt;
  const int b = tid * q + std::min(tid, r);
  return {b, b + q + (tid < r ? 1 : 0)};
}

// One Linear split across the team: by rows when there are enough of them (every
// thread streams the whole panel set from L2), else by whole output panels.
inline void linear(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e,
                   int tid, int nt) {
  if (nt == 1) return gemm(w, x, M, ldx, y, ldy, e);
  if (M >= 64) {
    const Range r = share(M, tid, nt);
    if (!r.empty())
      gemm(w, x + static_cast<size_t>(r.b) * ldx, r.e - r.b, ldx, y + static_cast<size_t>(r.b) * ldy, ldy, e);
    return;
  }
  const int panels = (w.N + w.nr - 1) / w.nr;
  const Range p = share(panels, tid, nt);
  if (!p.empty()) gemm(w, x, M, ldx, y, ldy, e, p.b * w.nr, std::min(p.e * w.nr, w.N));
}

// LayerNorm (eps 1e-5) of `rows` contiguous rows of width dim, split by rows.
inline void layernorm(const float* g, const float* b, int dim, const float* x, int rows, float* y, int tid,
                      int nt) {
  const Range r = share(rows, tid, nt);
  if (!r.empty())
    imutext::layernorm(x + static_cast<size_t>(r.b) * dim, r.e - r.b, dim, dim, g, b, kLnEps,
                       y + static_cast<size_t>(r.b) * dim, dim);
}

}  // namespace imutext::team
