// int8 GEMM on AVX-VNNI (the VEX form of vpdpbusd on ymm, without AVX-512): per group of
// four k steps (gemm.h's int8 panels) the tile loads 16 columns' words (two ymm) and,
// per row, broadcasts x's word, uint8 q_x + 128 (I8Form::kU8), and issues two vpdpbusd:
// each int32 lane adds the four u8 × s8 products of its column. The +128 is taken back
// by starting every sum at −128·colsum, so the int32 result is Σ q_x·q_w exactly, then
// SPEC §11's dequantization. Registers: 12 accumulators + 2 weights + 1 broadcast = 15
// of 16 ymm at MR = 6. Compiled with -mavxvnni on top of the AVX2 flags; entered only
// when has_ext(CpuExt::kAvxVnni) (GemmVariant::supported).
#include <immintrin.h>

#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_avx2_tile.h"
#include "kernels/gemm/gemm_driver.h"

namespace imutext {
namespace {

constexpr int kNr = 16;
constexpr int kPrefetch = 512;  // words ahead, 2 KB: as the AVX2 tiles (gemm_avx2.cpp)

// acc + the four u8 × s8 products of each lane. By inline asm: with the intrinsic GCC 12
// kept copying each sum to another register around its vpdpbusd (and storing them to the
// stack), as for the zmm form (gemm_avx512vnni.cpp); seen in the disassembly.
inline __m256i dpbusd(__m256i acc, __m256i u8, __m256i s8) {
  __asm__("%{vex%} vpdpbusd %2, %1, %0" : "+x"(acc) : "x"(u8), "xm"(s8));
  return acc;
}

template <int MR, int NV, bool PF>
struct VnniTile {
  static void run(int groups, const uint32_t* __restrict x, int64_t ldx, const float* __restrict panel,
                  float* __restrict y, int64_t ldy, Epilogue e, int cols) {
    __m256i acc[MR][NV];
    for (int v = 0; v < NV; ++v) {
      const __m256i start = avx2::u8_offset(panel, v);
      for (int r = 0; r < MR; ++r) acc[r][v] = start;
    }
    const float* __restrict w = panel + detail::kGemmI8Head * kNr;
    for (int g = 0; g < groups; ++g, w += kNr) {
      if constexpr (PF) _mm_prefetch(reinterpret_cast<const char*>(w + kPrefetch), _MM_HINT_T0);
      __m256i wv[NV];
      for (int v = 0; v < NV; ++v) wv[v] = _mm256_castps_si256(_mm256_load_ps(w + 8 * v));
      for (int r = 0; r < MR; ++r) {
        const __m256i xb = _mm256_set1_epi32(static_cast<int>(x[r * ldx + 1 + g]));
        for (int v = 0; v < NV; ++v) acc[r][v] = dpbusd(acc[r][v], xb, wv[v]);
      }
    }
    avx2::store_i8<MR, NV>(acc, x, ldx, panel, y, ldy, e, cols);
  }
};

constexpr GemmVariant kVariants[] = {
    {"i8-gemm-6x16-avx2vnni", GemmIsa::kAvx2, 6, kNr,
     detail::gemm_panels_i8<VnniTile, 6, kNr, true, avx2::quantize_rows<I8Form::kU8>, I8Form::kU8>, true,
     GemmType::kInt8, CpuExt::kAvxVnni, avx2::quantize_rows<I8Form::kU8>, I8Form::kU8,
     detail::gemm_panels_i8_quantized<VnniTile, 6, kNr, true>},
};

}  // namespace

namespace detail {
std::span<const GemmVariant> gemm_variants_avx2vnni() { return kVariants; }
}  // namespace detail

}  // namespace imutext
