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
#include <type_traits>
#include <utility>

#include "kernels/gemm/gemm.h"

namespace imutext::detail {

// y[0..R, 0..cols) = epilogue(bias + x·panel), cols ≤ NV·NR/2 live columns. X is float
// (kF32: K steps of x; kBf16 on AVX2/NEON: 2⌈K/2⌉ rounded values, `k` counts pairs) or
// uint32_t (kBf16: ⌈K/2⌉ bf16 pairs of x, `k` counts pairs; kInt8: quantized rows of
// gemm.h's I8Form, s_x first, `k` counts groups of four).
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

// Accumulators a tile keeps per k step decide how many partial sums over k it needs:
// fewer than 8 independent FMA chains wait on the FMA latency (4 cycles, 2 per cycle
// on the x86 and ARM cores here), so small tiles (M = 1…3) keep C sums over k mod C.
constexpr int gemm_partials(int accumulators) { return accumulators >= 8 ? 1 : accumulators >= 4 ? 2 : 4; }

// The bf16 tiles' k loop: step(c, q) for every pair step q, in groups of C so that
// partial sum c takes the steps q ≡ c (mod C), then the tail on sum 0 (C = 1 has none).
// The AVX-512 tiles use it; the AVX2 and NEON ones write their loops out (see there).
template <int C, class Step>
inline void for_pair_steps(int pairs, Step&& step) {
  int q = 0;
#pragma GCC unroll 2
  for (; q + C <= pairs; q += C)
    for (int c = 0; c < C; ++c) step(c, q + c);
  if constexpr (C > 1)
    for (; q < pairs; ++q) step(0, q);
}

// The rounding of x to bf16 for the bf16 tiles (gemm_vec.h's bf16_round_rows, or an
// ISA's conversion instruction), rows × K floats (row stride ldx) into 2⌈K/2⌉ values a
// row (an odd K ends each row with a zero). Two forms, by what the tile broadcasts per row:
//   uint16_t dst: the bf16 halves; the tile reads a row as ⌈K/2⌉ uint32_t pair words
//                 (vdpbf16ps multiplies them as they are; the AVX-512 widening and
//                 scalar tiles widen them);
//   float dst:    the rounded values widened back to float32 (same numbers, twice the
//                 bytes: a 128 KB stack buffer); the tile reads a row as 2⌈K/2⌉ floats and broadcasts one per
//                 half of a pair step, as the f32 tile does. For ISAs with no
//                 broadcast-and-widen (AVX2, NEON): widening x in the tile would cost
//                 two ALU ops per row and pair step, on every panel.
template <class X>
using Bf16RoundFnT = void (*)(const float* x, int rows, int64_t ldx, int K, X* dst);
using Bf16RoundFn = Bf16RoundFnT<uint16_t>;

// gemm_panels_bf16: weights of at most this many bytes stay in L1, where a variant may
// round x in small chunks (its SmallChunk argument).
inline constexpr size_t kGemmBf16L1WeightBytes = 32 * 1024;

template <class X>
X bf16_round_dst(Bf16RoundFnT<X>);  // the element a Round writes (unevaluated only)

// x converted chunk by chunk into a stack buffer of kBytes, then the panel loop on each
// chunk: the part the bf16 and int8 paths share. convert(m0, rows, buf) writes rows
// [m0, m0 + rows) of x as the tile reads them, `row` X elements each; `steps` is the
// panel's k steps, `chunk` the rows per chunk (at most kBytes / (row·sizeof(X))).
template <class X, template <int, int, bool> class Tile, int MR, int NR, bool kPrefetch, size_t kBytes, class Convert>
void gemm_panels_chunked(const float* packed, size_t panel_floats, int steps, int row, int chunk, int M, float* y,
                         int ldy, Epilogue e, int n_begin, int n_end, Convert&& convert) {
  alignas(64) X buf[kBytes / sizeof(X)];
  for (int m0 = 0; m0 < M; m0 += chunk) {
    const int rows = std::min(chunk, M - m0);
    convert(m0, rows, buf);
    gemm_panel_loop<X, Tile, MR, NR, kPrefetch>(packed, panel_floats, steps, buf, rows, row,
                                                y + static_cast<int64_t>(m0) * ldy, ldy, e, n_begin, n_end);
  }
}

// kBf16: x rounded once per chunk of rows that fits the stack buffer (every GEMM of the
// base window is one chunk, so the panels stream once; SmallChunk below cuts smaller
// ones when the weights stay in L1), then the panel loop on the rounded rows (pair
// words or floats, as Round writes them).
template <template <int, int, bool> class Tile, int MR, int NR, bool kPrefetch, auto Round, size_t SmallChunk = 0>
void gemm_panels_bf16(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int n_begin,
                      int n_end) {
  using Dst = decltype(bf16_round_dst(Round));
  using X = std::conditional_t<std::is_same_v<Dst, float>, float, uint32_t>;  // what the tile reads
  if (n_end < 0) n_end = w.N;
  const int pairs = (w.K + 1) / 2;
  const int row = std::is_same_v<X, float> ? 2 * pairs : pairs;  // X elements per rounded row
  // kGemmBf16StackBytes of pairs, twice that of floats: the same rows per chunk either
  // way, so the base window's largest K (20 × 1536) is one chunk in both forms
  constexpr size_t kBytes = kGemmBf16StackBytes * (std::is_same_v<X, float> ? 2 : 1);
  int chunk = std::max(1, static_cast<int>(kBytes / 4) / row);  // gemm() refuses K > kGemmBf16MaxK
  // SmallChunk > 0 and weights that stay in L1 (the sensor GEMMs): x in chunks of whole
  // row blocks of about SmallChunk bytes, so that the tiles read the rounded rows from
  // L1 (all 480 rows at K = 64 are 61 KB, past a 48 KB L1) and the rounding of one chunk
  // overlaps the dot products of the last. Pays only where the tile is fast enough for
  // the rounding to matter: vdpbf16ps (480×64→16 0.84× at 4 KB, the best of 2–16 KB);
  // the widening tiles ran 4–17 % slower with it (bench/RESULTS.md).
  const size_t panels = static_cast<size_t>((n_end - n_begin + NR - 1) / NR);
  if (SmallChunk > 0 && panels * NR * (pairs + 1) * 4 <= kGemmBf16L1WeightBytes)
    chunk = std::min(chunk, std::max(MR, static_cast<int>(SmallChunk / 4) / row / MR * MR));
  gemm_panels_chunked<X, Tile, MR, NR, kPrefetch, kBytes>(w.data, static_cast<size_t>(NR) * (pairs + 1), pairs, row,
                                                          chunk, M, y, ldy, e, n_begin, n_end,
                                                          [&](int m0, int rows, X* buf) {
                                                            const float* xr = x + static_cast<int64_t>(m0) * ldx;
                                                            // contiguous rows (and an even K: no pad between them)
                                                            // round as one long row, without the per-row loop overhead
                                                            // (at K = 16 a third of the call)
                                                            if (ldx == w.K && w.K % 2 == 0)
                                                              Round(xr, 1, 0, rows * w.K, reinterpret_cast<Dst*>(buf));
                                                            else
                                                              Round(xr, rows, ldx, w.K, reinterpret_cast<Dst*>(buf));
                                                          });
}

// kInt8: x quantized per row (SPEC §11) by Quant into Form rows (gemm.h), in chunks of
// kGemmBf16StackBytes (every GEMM of the base window is one chunk: a kU8 row is K + 4
// bytes, half a bf16 row), then the panel loop on the quantized rows. A panel holds
// bias, s_w and colsum (3·NR words) before its ⌈K/4⌉ groups.
inline constexpr int kGemmI8Head = 3;  // header rows of an int8 panel (gemm.h)
// GemmVariant::run_quantized: the panel loop on rows quantized by the caller.
template <template <int, int, bool> class Tile, int MR, int NR, bool kPrefetch>
void gemm_panels_i8_quantized(const PackedGemm& w, const uint32_t* q, int M, int64_t ldq, float* y, int ldy, Epilogue e,
                              int n_begin, int n_end) {
  if (n_end < 0) n_end = w.N;
  const int groups = (w.K + 3) / 4;
  gemm_panel_loop<uint32_t, Tile, MR, NR, kPrefetch>(w.data, static_cast<size_t>(NR) * (groups + kGemmI8Head), groups,
                                                     q, M, ldq, y, ldy, e, n_begin, n_end);
}
template <template <int, int, bool> class Tile, int MR, int NR, bool kPrefetch, I8QuantFn Quant, I8Form Form>
void gemm_panels_i8(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int n_begin,
                    int n_end) {
  if (n_end < 0) n_end = w.N;
  const int groups = (w.K + 3) / 4, row = i8_row_words(w.K, Form);
  constexpr size_t kBytes = kGemmBf16StackBytes;
  const int chunk = gemm_i8_chunk_rows(w.K, Form);
  gemm_panels_chunked<uint32_t, Tile, MR, NR, kPrefetch, kBytes>(
      w.data, static_cast<size_t>(NR) * (groups + kGemmI8Head), groups, row, chunk, M, y, ldy, e, n_begin, n_end,
      [&](int m0, int rows, uint32_t* buf) { Quant(x + static_cast<int64_t>(m0) * ldx, rows, ldx, w.K, buf); });
}

}  // namespace imutext::detail
