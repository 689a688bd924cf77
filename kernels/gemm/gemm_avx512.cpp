// AVX-512 GEMM variants: an MR×32 register tile (two zmm accumulators per row) over
// the NR = 32 packed panels of gemm.h. Intrinsics, not xsimd: xsimd 8.1 has no
// AVX-512 FMA, masked loads/stores or scalef, which the tile and its tails need.
//
// Per k step the tile loads the panel's 32 weights (two zmm, in memory order) and, for
// each row, broadcasts x[r, k] (folded into the FMA as a {1to16} memory operand) and
// issues two vfmadd231ps: 2·MR FMAs per 2 + MR loads, all accumulators in registers.
// MR = 12 leaves 32 − 24 − 2 = 6 zmm free; the K loop is unrolled by 2 without spills
// (the objdump check is in bench/RESULTS.md). A tail panel with ≤ 16 live columns runs an
// MR×16 tile so that N = 16, 48, 72… waste no FMAs on padding. N tails are masked
// stores; the panel and row-block loop is kernels/gemm/gemm_driver.h.
#include <immintrin.h>

#include "kernels/common/vmath.h"
#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_driver.h"

namespace imutext {
namespace {

constexpr int kNr = 32;
// Software prefetch distance, floats ahead in the packed weights (2 KB, 16 k steps),
// issued by the first row block of each panel (gemm_driver.h). Why: in the graph the
// weights are cold (20 MB per base window through a 1–2 MB L2) and the hardware
// prefetcher alone does not keep up; the distance is the best of those measured
// (bench/RESULTS.md, "Cold weights and software prefetch"). Panels are contiguous, so
// the address runs on into the next panel; past the end of the buffer a prefetch is
// harmless (it never faults).
constexpr int kPrefetch = 512;

// One MR×(16·NV) tile: y[0..MR, 0..16·NV) = epilogue(bias + x·panel) with the columns
// masked by m0 (first 16) and m1 (second 16).
template <int MR, int NV, bool PF>
void tile(int K, const float* __restrict x, int64_t ldx, const float* __restrict panel, float* __restrict y,
          int64_t ldy, Epilogue e, __mmask16 m0, __mmask16 m1) {
  // A tile of fewer than 8 accumulators would wait on FMA latency (4 cycles, 2 per
  // cycle), so small tiles (M = 1…3) keep C independent partial sums over k mod C.
  constexpr int C = MR * NV >= 8 ? 1 : MR * NV >= 4 ? 2 : 4;
  __m512 acc[C][MR][NV];
  for (int v = 0; v < NV; ++v) {
    const __m512 b = _mm512_load_ps(panel + 16 * v);
    for (int r = 0; r < MR; ++r) {
      acc[0][r][v] = b;
      for (int c = 1; c < C; ++c) acc[c][r][v] = _mm512_setzero_ps();
    }
  }
  const float* __restrict w = panel + kNr;
  int k = 0;
#pragma GCC unroll 2
  for (; k + C <= K; k += C, w += C * kNr) {
    for (int c = 0; c < C; ++c) {
      if constexpr (PF) {
        _mm_prefetch(reinterpret_cast<const char*>(w + c * kNr + kPrefetch), _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(w + c * kNr + kPrefetch + 16), _MM_HINT_T0);
      }
      __m512 wv[NV];
      for (int v = 0; v < NV; ++v) wv[v] = _mm512_load_ps(w + c * kNr + 16 * v);
      for (int r = 0; r < MR; ++r) {
        const __m512 xb = _mm512_set1_ps(x[r * ldx + k + c]);
        for (int v = 0; v < NV; ++v) acc[c][r][v] = _mm512_fmadd_ps(xb, wv[v], acc[c][r][v]);
      }
    }
  }
  for (; k < K; ++k, w += kNr) {  // K tail when C > 1
    for (int v = 0; v < NV; ++v) {
      const __m512 wv = _mm512_load_ps(w + 16 * v);
      for (int r = 0; r < MR; ++r) acc[0][r][v] = _mm512_fmadd_ps(_mm512_set1_ps(x[r * ldx + k]), wv, acc[0][r][v]);
    }
  }
  for (int c = 1; c < C; ++c)
    for (int r = 0; r < MR; ++r)
      for (int v = 0; v < NV; ++v) acc[0][r][v] = _mm512_add_ps(acc[0][r][v], acc[c][r][v]);
  const __mmask16 mask[2] = {m0, m1};
  for (int r = 0; r < MR; ++r) {
    float* yr = y + r * ldy;
    for (int v = 0; v < NV; ++v) {
      __m512 a = acc[0][r][v];
      if (e == Epilogue::kBiasGelu) a = vec::gelu_v<xsimd::avx512f>(a);
      if (e == Epilogue::kBiasResidual) a = _mm512_add_ps(a, _mm512_maskz_loadu_ps(mask[v], yr + 16 * v));
      _mm512_mask_storeu_ps(yr + 16 * v, mask[v], a);
    }
  }
}

// The driver's tile interface: the N-tail masks from the live column count.
template <int MR, int NV, bool PF>
struct Tile {
  static void run(int K, const float* x, int64_t ldx, const float* panel, float* y, int64_t ldy, Epilogue e, int cols) {
    const auto lanes = [](int n) { return static_cast<__mmask16>(n >= 16 ? 0xFFFF : n <= 0 ? 0 : (1u << n) - 1); };
    tile<MR, NV, PF>(K, x, ldx, panel, y, ldy, e, lanes(cols), lanes(cols - 16));
  }
};

constexpr GemmVariant kVariants[] = {
    {"f32-gemm-12x32-avx512", GemmIsa::kAvx512, 12, kNr, detail::gemm_panels<Tile, 12, kNr, true>, true},
    {"f32-gemm-8x32-avx512", GemmIsa::kAvx512, 8, kNr, detail::gemm_panels<Tile, 8, kNr, true>, false},
};

}  // namespace

namespace detail {
std::span<const GemmVariant> gemm_variants_avx512() { return kVariants; }
}  // namespace detail

}  // namespace imutext
