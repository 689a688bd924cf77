#pragma once
// What the AVX-512 GEMM tiles share (gemm_avx512.cpp: f32 and widening bf16;
// gemm_avx512bf16.cpp: vdpbf16ps): the N-tail masks, the accumulator setup from the
// panel's bias, the epilogue and masked store, the rounding of x to bf16 pairs. Only
// those units include it, each compiled with its AVX-512 flags.
#include <immintrin.h>

#include <cstdint>

#include "kernels/common/vmath.h"
#include "kernels/gemm/gemm.h"

namespace imutext::avx512 {

// lanes [0, n) of 16, n clamped to [0, 16]
inline __mmask16 lanes(int n) { return static_cast<__mmask16>(n >= 16 ? 0xFFFF : n <= 0 ? 0 : (1u << n) - 1); }

// acc[r][v] = the panel's bias: MR rows, NV halves.
template <int MR, int NV>
inline void init_acc(__m512 (&acc)[MR][NV], const float* panel) {
  for (int v = 0; v < NV; ++v) {
    const __m512 b = _mm512_load_ps(panel + 16 * v);
    for (int r = 0; r < MR; ++r) acc[r][v] = b;
  }
}

// y[r, 0..16·NV) (op)= epilogue(acc) with the columns masked to `cols` live ones.
template <int MR, int NV>
inline void store_acc(__m512 (&acc)[MR][NV], float* y, int64_t ldy, Epilogue e, int cols) {
  const __mmask16 mask[2] = {lanes(cols), lanes(cols - 16)};
  for (int r = 0; r < MR; ++r) {
    float* yr = y + r * ldy;
    for (int v = 0; v < NV; ++v) {
      __m512 a = acc[r][v];
      if (e == Epilogue::kBiasGelu) a = vec::gelu_v<xsimd::avx512f>(a);
      if (e == Epilogue::kBiasResidual) a = _mm512_add_ps(a, _mm512_maskz_loadu_ps(mask[v], yr + 16 * v));
      _mm512_mask_storeu_ps(yr + 16 * v, mask[v], a);
    }
  }
}

// Every row's sums run k = 0…K−1 in order into one accumulator, whatever the tile's row
// count: a row of y is the same bits whatever M, row block or thread split computed it
// (gemm.h). So small tiles (M = 1…3) do not split k into partial sums to hide the FMA
// latency: that would change their rounding (in the base model only the offline
// 1×96→96 GEMV runs such a tile).
// The bf16 tiles' k loop: step(q) for every pair step q.
template <class Step>
inline void for_pair_steps(int pairs, Step&& step) {
#pragma GCC unroll 2
  for (int q = 0; q < pairs; ++q) step(q);
}

// Software prefetch of both 64-byte lines of a 32-column panel row (128 bytes of bf16
// pairs or float32 halves) `ahead` 4-byte words past p.
inline void prefetch_panel_row(const uint32_t* p, int ahead) {
  _mm_prefetch(reinterpret_cast<const char*>(p + ahead), _MM_HINT_T0);
  _mm_prefetch(reinterpret_cast<const char*>(p + ahead + 16), _MM_HINT_T0);
}

}  // namespace imutext::avx512
