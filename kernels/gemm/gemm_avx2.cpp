// AVX2 GEMM variant: a 6×16 register tile (two ymm per row, 12 accumulators + 2
// weight vectors + 1 broadcast = 15 of 16 ymm) over NR = 16 panels; the same shape
// of code as gemm_avx512.cpp, the same driver loop (kernels/gemm/gemm_driver.h). Built
// with -march=x86-64-v3 (CMakeLists.txt). Intrinsics: xsimd 8.1 has no masked
// loads/stores for the N tails.
#include <immintrin.h>

#include <algorithm>

#include "kernels/common/vmath.h"
#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_driver.h"

namespace imutext {
namespace {

constexpr int kNr = 16, kMr = 6;
// Software prefetch of the packed weights, as in gemm_avx512.cpp (first row block of
// each panel; one 64-byte line per k step, the panel row): 2 KB ahead, for the same
// reason (cold weights; measured in bench/RESULTS.md).
constexpr int kPrefetch = 512;

// lanes [0, n) set, n clamped to [0, 8]
__m256i lane_mask(int n) {
  const __m256i idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(std::clamp(n, 0, 8)), idx);
}

// y[r, 0..cols) (op)= epilogue(out[r, ·]) for a parked MR×(8·NV) tile.
__attribute__((noinline)) void epilogue_avx2(const float* out, int rows, int nv, float* y, int64_t ldy, Epilogue e,
                                             int cols) {
  const __m256i mask[2] = {lane_mask(cols), lane_mask(cols - 8)};
  for (int r = 0; r < rows; ++r) {
    float* yr = y + r * ldy;
    for (int v = 0; v < nv; ++v) {
      __m256 a = _mm256_load_ps(out + (r * nv + v) * 8);
      if (e == Epilogue::kBiasGelu) a = vec::gelu_v<xsimd::fma3<xsimd::avx2>>(a);
      if (e == Epilogue::kBiasResidual) a = _mm256_add_ps(a, _mm256_maskload_ps(yr + 8 * v, mask[v]));
      _mm256_maskstore_ps(yr + 8 * v, mask[v], a);
    }
  }
}

template <int MR, int NV, bool PF>
void tile(int K, const float* __restrict x, int64_t ldx, const float* __restrict panel, float* __restrict y,
          int64_t ldy, Epilogue e, int cols) {
  // Fewer than 8 accumulators would wait on FMA latency: the full 6-row tile of one
  // half (6 accumulators) keeps C = 2 partial sums over k (k mod C). C is the full
  // tile's, not this block's rows: a row of y must be the same bits whatever M or row
  // block computed it (gemm.h), so every NV = 1 tile sums as the 6-row one does. C = 1
  // keeps a plain loop: GCC 12 spills the 6×16 tile's accumulators on every k step if
  // the K tail loop sits next to it.
  constexpr int C = kMr * NV >= 8 ? 1 : 2;
  __m256 acc[MR][NV];
  const float* __restrict w = panel + kNr;
  if constexpr (C == 1) {
    for (int v = 0; v < NV; ++v) {
      const __m256 b = _mm256_load_ps(panel + 8 * v);
      for (int r = 0; r < MR; ++r) acc[r][v] = b;
    }
    for (int k = 0; k < K; ++k, w += kNr) {
      if constexpr (PF) _mm_prefetch(reinterpret_cast<const char*>(w + kPrefetch), _MM_HINT_T0);
      __m256 wv[NV];
      for (int v = 0; v < NV; ++v) wv[v] = _mm256_load_ps(w + 8 * v);
      for (int r = 0; r < MR; ++r) {
        const __m256 xb = _mm256_set1_ps(x[r * ldx + k]);
        for (int v = 0; v < NV; ++v) acc[r][v] = _mm256_fmadd_ps(xb, wv[v], acc[r][v]);
      }
    }
  } else {
    __m256 part[C][MR][NV];
    for (int v = 0; v < NV; ++v) {
      const __m256 b = _mm256_load_ps(panel + 8 * v);
      for (int r = 0; r < MR; ++r) {
        part[0][r][v] = b;
        for (int c = 1; c < C; ++c) part[c][r][v] = _mm256_setzero_ps();
      }
    }
    int k = 0;
    for (; k + C <= K; k += C, w += C * kNr) {
      for (int c = 0; c < C; ++c) {
        if constexpr (PF) _mm_prefetch(reinterpret_cast<const char*>(w + c * kNr + kPrefetch), _MM_HINT_T0);
        __m256 wv[NV];
        for (int v = 0; v < NV; ++v) wv[v] = _mm256_load_ps(w + c * kNr + 8 * v);
        for (int r = 0; r < MR; ++r) {
          const __m256 xb = _mm256_set1_ps(x[r * ldx + k + c]);
          for (int v = 0; v < NV; ++v) part[c][r][v] = _mm256_fmadd_ps(xb, wv[v], part[c][r][v]);
        }
      }
    }
    for (; k < K; ++k, w += kNr) {
      for (int v = 0; v < NV; ++v) {
        const __m256 wv = _mm256_load_ps(w + 8 * v);
        for (int r = 0; r < MR; ++r) part[0][r][v] = _mm256_fmadd_ps(_mm256_set1_ps(x[r * ldx + k]), wv, part[0][r][v]);
      }
    }
    for (int r = 0; r < MR; ++r)
      for (int v = 0; v < NV; ++v) {
        acc[r][v] = part[0][r][v];
        for (int c = 1; c < C; ++c) acc[r][v] = _mm256_add_ps(acc[r][v], part[c][r][v]);
      }
  }
  // Park the sums in a stack tile and run the epilogue from there: with the GELU
  // inlined next to the K loop, GCC 12 otherwise spills every accumulator to the
  // stack on each k step (16 ymm are not enough for both).
  alignas(32) float out[MR][8 * NV];
  for (int r = 0; r < MR; ++r)
    for (int v = 0; v < NV; ++v) _mm256_store_ps(&out[r][8 * v], acc[r][v]);
  epilogue_avx2(&out[0][0], MR, NV, y, ldy, e, cols);
}

template <int MR, int NV, bool PF>
struct Tile {
  static void run(int K, const float* x, int64_t ldx, const float* panel, float* y, int64_t ldy, Epilogue e, int cols) {
    tile<MR, NV, PF>(K, x, ldx, panel, y, ldy, e, cols);
  }
};

constexpr GemmVariant kVariants[] = {
    {"f32-gemm-6x16-avx2", GemmIsa::kAvx2, kMr, kNr, detail::gemm_panels<Tile, kMr, kNr, true>, true},
};

}  // namespace

namespace detail {
std::span<const GemmVariant> gemm_variants_avx2() { return kVariants; }
}  // namespace detail

}  // namespace imutext
