// int8 GEMM on the ARMv8.2 dot product (sdot; AArch64 builds only, compiled with
// -march=armv8.2-a+dotprod for this unit alone and entered only when the kernel reports
// HWCAP_ASIMDDP: has_ext(CpuExt::kNeonDot)). sdot adds, into each int32 lane, the four
// int8 products of that lane's 4 bytes, which is gemm.h's int8 panel word (four k steps
// of one column) against x's group word repeated in every lane (ld1r): one sdot is 16
// multiply-adds for 4 columns. Both operands are signed (I8Form::kS8), so no offset.
// Registers: MR·4 accumulators + 4 weights + MR x words: 24 of 32 at MR = 4 (5 rows,
// 29, left GCC no room for the ld1r of the next group). Then SPEC §11's dequantization
// and the NEON epilogue (gemm_neon_tile.h).
#include <arm_neon.h>

#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_driver.h"
#include "kernels/gemm/gemm_neon_tile.h"

namespace imutext {
namespace {

constexpr int kNr = 16;
constexpr int kPrefetch = 512;  // words ahead (2 KB), as gemm_neon.cpp's tiles

template <int MR, int NV, bool PF>
struct DotTile {
  static void run(int groups, const uint32_t* __restrict x, int64_t ldx, const float* __restrict panel,
                  float* __restrict y, int64_t ldy, Epilogue e, int cols) {
    constexpr int Q = 2 * NV;  // q registers (4 columns each) per row
    int32x4_t acc[MR][Q];
    IMUTEXT_UNROLL
    for (int r = 0; r < MR; ++r) IMUTEXT_UNROLL
    for (int q = 0; q < Q; ++q) acc[r][q] = vdupq_n_s32(0);
    const auto* __restrict w = reinterpret_cast<const uint32_t*>(panel + detail::kGemmI8Head * kNr);
    for (int g = 0; g < groups; ++g, w += kNr) {
      if constexpr (PF) __builtin_prefetch(w + kPrefetch, 0, 3);
      int8x16_t wv[Q];
      IMUTEXT_UNROLL
      for (int q = 0; q < Q; ++q) wv[q] = vreinterpretq_s8_u32(vld1q_u32(w + 4 * q));
      IMUTEXT_UNROLL
      for (int r = 0; r < MR; ++r) {
        const int8x16_t xq = vreinterpretq_s8_u32(vld1q_dup_u32(x + r * ldx + 1 + g));
        IMUTEXT_UNROLL
        for (int q = 0; q < Q; ++q) acc[r][q] = vdotq_s32(acc[r][q], wv[q], xq);
      }
    }
    neon::store_i8<MR, NV>(acc, x, ldx, panel, y, ldy, e, cols);
  }
};

constexpr GemmVariant kVariants[] = {
    {"i8-gemm-4x16-neondot", GemmIsa::kNeon, 4, kNr,
     detail::gemm_panels_i8<DotTile, 4, kNr, true, neon::quantize_rows_s8, I8Form::kS8>, true, GemmType::kInt8,
     CpuExt::kNeonDot, neon::quantize_rows_s8, I8Form::kS8, detail::gemm_panels_i8_quantized<DotTile, 4, kNr, true>},
};

}  // namespace

namespace detail {
std::span<const GemmVariant> gemm_variants_neondot() { return kVariants; }
}  // namespace detail

}  // namespace imutext
