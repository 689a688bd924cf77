#pragma once
// The loop every GEMM variant shares (gemm.cpp, gemm_avx2.cpp, gemm_avx512.cpp): the
// output columns [n_begin, n_end) walked panel by panel (NR columns each, the packed
// layout of gemm.h), each panel's M rows cut into near-equal blocks of at most MR rows
// (M = 20 with MR = 12 runs as 2 × 10, not 12 + 8), each block one call of a register
// tile. Tile<R, NV, PF>::run is the R-row tile over NV halves of NR/2 columns: a tail
// panel with ≤ NR/2 live columns runs the NV = 1 tile, so N = 16, 48, 72… waste no
// FMAs on padding. Each ISA's translation unit includes this header, so the loop is
// compiled with that unit's flags around its own tiles.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <utility>

#include "kernels/gemm/gemm.h"

namespace imutext::detail {

// y[0..R, 0..cols) = epilogue(bias + x·panel), cols ≤ NV·NR/2 live columns.
using GemmTileFn = void (*)(int K, const float* x, int64_t ldx, const float* panel, float* y, int64_t ldy, Epilogue e,
                            int cols);

// Tile<R, NV, PF>: PF = the tile software-prefetches the weights ahead of it (see
// gemm_avx512.cpp). Only the first row block of a panel streams the panel from memory;
// the later blocks find it in L1/L2, so they run the PF = false tile and spend no
// load-port slots on prefetches (which cost the many-block M = 480, K = 16 shapes;
// bench/RESULTS.md).
template <template <int, int, bool> class Tile, int NV, bool PF, int... R>
constexpr std::array<GemmTileFn, sizeof...(R) + 1> gemm_tile_table(std::integer_sequence<int, R...>) {
  return {nullptr, &Tile<R + 1, NV, PF>::run...};  // indexed by the block's row count
}

template <template <int, int, bool> class Tile, int MR, int NR, bool kPrefetch = false>
void gemm_panels(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int n_begin,
                 int n_end) {
  using Seq = std::make_integer_sequence<int, MR>;
  static constexpr auto full = gemm_tile_table<Tile, 2, false>(Seq{});
  static constexpr auto half = gemm_tile_table<Tile, 1, false>(Seq{});
  static constexpr auto full_pf = gemm_tile_table<Tile, 2, kPrefetch>(Seq{});
  static constexpr auto half_pf = gemm_tile_table<Tile, 1, kPrefetch>(Seq{});
  const int K = w.K;
  if (n_end < 0) n_end = w.N;
  if (M <= 0) return;
  // near-equal row blocks: `blocks` of `base` or `base + 1` rows
  const int blocks = (M + MR - 1) / MR, base = M / blocks, extra = M % blocks;
  for (int n0 = n_begin; n0 < n_end; n0 += NR) {
    const float* panel = w.data + static_cast<size_t>(n0 / NR) * NR * (K + 1);
    const int cols = std::min(NR, n_end - n0);
    const bool narrow = cols <= NR / 2;
    int m0 = 0;
    for (int b = 0; b < blocks; ++b) {
      const int rows = base + (b < extra);
      const auto& table = b == 0 ? (narrow ? half_pf : full_pf) : (narrow ? half : full);
      table[rows](K, x + static_cast<int64_t>(m0) * ldx, ldx, panel, y + static_cast<int64_t>(m0) * ldy + n0, ldy, e,
                  cols);
      m0 += rows;
    }
  }
}

}  // namespace imutext::detail
