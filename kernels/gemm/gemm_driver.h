#pragma once
// The loop every GEMM variant shares (gemm.cpp, gemm_avx2.cpp, gemm_avx512*.cpp): the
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

// y[0..R, 0..cols) = epilogue(bias + x·panel), cols ≤ NV·NR/2 live columns. X is float
// (kF32: K steps of x) or uint32_t (kBf16: ⌈K/2⌉ bf16 pairs of x, `k` counts pairs).
template <class X>
using GemmTileFnT = void (*)(int k, const X* x, int64_t ldx, const float* panel, float* y, int64_t ldy, Epilogue e,
                             int cols);
using GemmTileFn = GemmTileFnT<float>;

// Tile<R, NV, PF>: PF = the tile software-prefetches the weights ahead of it (see
// gemm_avx512.cpp). Only the first row block of a panel streams the panel from memory;
// the later blocks find it in L1/L2, so they run the PF = false tile and spend no
// load-port slots on prefetches (which cost the many-block M = 480, K = 16 shapes;
// bench/RESULTS.md).
template <class X, template <int, int, bool> class Tile, int NV, bool PF, int... R>
constexpr std::array<GemmTileFnT<X>, sizeof...(R) + 1> gemm_tile_table(std::integer_sequence<int, R...>) {
  return {nullptr, &Tile<R + 1, NV, PF>::run...};  // indexed by the block's row count
}

// The loop itself, over panels of `panel_floats` floats each holding `k` steps.
template <class X, template <int, int, bool> class Tile, int MR, int NR, bool kPrefetch>
void gemm_panel_loop(const float* packed, size_t panel_floats, int k, const X* x, int M, int64_t ldx, float* y,
                     int64_t ldy, Epilogue e, int n_begin, int n_end) {
  using Seq = std::make_integer_sequence<int, MR>;
  static constexpr auto full = gemm_tile_table<X, Tile, 2, false>(Seq{});
  static constexpr auto half = gemm_tile_table<X, Tile, 1, false>(Seq{});
  static constexpr auto full_pf = gemm_tile_table<X, Tile, 2, kPrefetch>(Seq{});
  static constexpr auto half_pf = gemm_tile_table<X, Tile, 1, kPrefetch>(Seq{});
  if (M <= 0) return;
  // near-equal row blocks: `blocks` of `base` or `base + 1` rows
  const int blocks = (M + MR - 1) / MR, base = M / blocks, extra = M % blocks;
  for (int n0 = n_begin; n0 < n_end; n0 += NR) {
    const float* panel = packed + static_cast<size_t>(n0 / NR) * panel_floats;
    const int cols = std::min(NR, n_end - n0);
    const bool narrow = cols <= NR / 2;
    int m0 = 0;
    for (int b = 0; b < blocks; ++b) {
      const int rows = base + (b < extra);
      const auto& table = b == 0 ? (narrow ? half_pf : full_pf) : (narrow ? half : full);
      table[rows](k, x + m0 * ldx, ldx, panel, y + m0 * ldy + n0, ldy, e, cols);
      m0 += rows;
    }
  }
}

template <template <int, int, bool> class Tile, int MR, int NR, bool kPrefetch = false>
void gemm_panels(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int n_begin,
                 int n_end) {
  if (n_end < 0) n_end = w.N;
  gemm_panel_loop<float, Tile, MR, NR, kPrefetch>(w.data, static_cast<size_t>(NR) * (w.K + 1), w.K, x, M, ldx, y, ldy,
                                                  e, n_begin, n_end);
}

// Rounds rows × K floats of x (row stride ldx) to bf16 into dst, row r at r·2⌈K/2⌉
// bf16 (an odd K ends each row with a zero): the pairs kBf16 tiles read. One per ISA
// unit, each rounding as kernels/common/bf16.h does.
using Bf16RoundFn = void (*)(const float* x, int rows, int64_t ldx, int K, uint16_t* dst);
void bf16_round_rows_scalar(const float* x, int rows, int64_t ldx, int K, uint16_t* dst);

// kBf16: x rounded once per chunk of rows that fits the stack buffer (every GEMM of the
// base window is one chunk, so the panels stream once), then the panel loop on pairs.
template <template <int, int, bool> class Tile, int MR, int NR, bool kPrefetch, Bf16RoundFn Round>
void gemm_panels_bf16(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int n_begin,
                      int n_end) {
  if (n_end < 0) n_end = w.N;
  const int pairs = (w.K + 1) / 2;
  constexpr int kWords = kGemmBf16StackBytes / 4;
  alignas(64) uint32_t buf[kWords];
  const int chunk = std::max(1, kWords / pairs);  // gemm() refuses K > 2·kWords
  for (int m0 = 0; m0 < M; m0 += chunk) {
    const int rows = std::min(chunk, M - m0);
    Round(x + static_cast<int64_t>(m0) * ldx, rows, ldx, w.K, reinterpret_cast<uint16_t*>(buf));
    gemm_panel_loop<uint32_t, Tile, MR, NR, kPrefetch>(w.data, static_cast<size_t>(NR) * (pairs + 1), pairs, buf, rows,
                                                       pairs, y + static_cast<int64_t>(m0) * ldy, ldy, e, n_begin,
                                                       n_end);
  }
}

}  // namespace imutext::detail
