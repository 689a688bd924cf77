// NEON GEMM variant (AArch64 builds only): a 5×16 register tile over NR = 16 packed
// panels of gemm.h, by the shared panel/row-block driver (kernels/gemm/gemm_driver.h).
//
// Why 5×16: AArch64 has 32 128-bit registers (4 floats). Per k step the tile loads the
// panel's 16 weights (4 q registers, in memory order) and, for each row, x[r, k] (4
// bytes into lane 0), then issues 4 fmla by element per row. GCC issues every row's x
// load of a k step ahead of the FMAs, so the registers a k step needs are MR·4
// accumulators + 4 weights + MR x values: 5 rows take 20 + 4 + 5 = 29 of 32, while 6
// rows (34) spilled two accumulators on every k step (seen in the disassembly). The
// 20 independent accumulators cover the FMA latency × throughput of the out-of-order
// cores (Cortex-A76: 4 cycles × 2 pipes = 8 needed). NR = 16 keeps whole registers in
// the NR/2 = 8-column halves the driver runs for narrow tail panels, and the model's
// M (480, 80, 40, 20) are multiples of 5, so row blocks are all full. Per k: 80 FMAs
// for 84 bytes loaded (tools/neon_report.py prints the counts from the disassembly).
// Intrinsics: xsimd 8.1 has no fmla by element.
#include <arm_neon.h>

#include "kernels/common/vmath.h"
#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_driver.h"

namespace imutext {
namespace {

constexpr int kNr = 16, kMr = 5;

// The row and register loops of a tile are unrolled early, so that GCC's
// scalar replacement turns acc[][] into registers. Left to the late complete unroll
// (GCC 12, AArch64) the array stays in memory and every accumulator is stored to the
// stack on each k step (seen in the disassembly; tools/neon_report.py checks for it).
#define IMUTEXT_UNROLL _Pragma("GCC unroll 16")
// Software prefetch distance in floats (2 KB, 32 k steps), issued by the first row block
// of each panel, as on x86 (the weights are cold in the graph). Not tuned: no ARM core
// to measure on here; 2 KB is the distance measured best on x86 (bench/RESULTS.md).
constexpr int kPrefetch = 512;

// y[r, 0..cols) (op)= epilogue(out[r, ·]) for a parked MR×(8·NV) tile. Out of line so
// that the GELU's registers never compete with the K loop's accumulators.
__attribute__((noinline)) void epilogue_neon(const float* out, int rows, int nv, float* y, int64_t ldy, Epilogue e,
                                             int cols) {
  const int width = 8 * nv;
  for (int r = 0; r < rows; ++r) {
    float* yr = y + r * ldy;
    for (int j = 0; j < width && j < cols; j += 4) {
      float32x4_t a = vld1q_f32(out + r * width + j);
      if (e == Epilogue::kBiasGelu) a = vec::gelu_v<xsimd::neon64>(a);
      if (cols - j >= 4) {
        if (e == Epilogue::kBiasResidual) a = vaddq_f32(a, vld1q_f32(yr + j));
        vst1q_f32(yr + j, a);
      } else {  // N tail: only the live columns are read and written
        float t[4];
        vst1q_f32(t, a);
        for (int i = 0; i < cols - j; ++i) yr[j + i] = e == Epilogue::kBiasResidual ? yr[j + i] + t[i] : t[i];
      }
    }
  }
}

// One MR×(8·NV) tile: NV halves of 8 columns, 2 q registers each.
template <int MR, int NV, bool PF>
void tile(int K, const float* __restrict x, int64_t ldx, const float* __restrict panel, float* __restrict y,
          int64_t ldy, Epilogue e, int cols) {
  constexpr int Q = 2 * NV;  // q registers per row
  // One accumulator per output, k summed in order: a row of y is the same bits whatever
  // M or row block computed it (gemm.h), so small tiles (M = 1…3) do not split k into
  // partial sums, whose rounding would differ from the full 5-row tile's. That tile has
  // ≥ 8 accumulators for either NV, enough to cover the FMA latency.
  static_assert(kMr * 2 >= 8, "the full tile of one half needs 8 accumulators");
  float32x4_t acc[MR][Q];
  const float* __restrict w = panel + kNr;
  IMUTEXT_UNROLL
  for (int q = 0; q < Q; ++q) {
    const float32x4_t b = vld1q_f32(panel + 4 * q);
    IMUTEXT_UNROLL
    for (int r = 0; r < MR; ++r) acc[r][q] = b;
  }
  for (int k = 0; k < K; ++k, w += kNr) {
    if constexpr (PF) __builtin_prefetch(w + kPrefetch, 0, 3);
    float32x4_t wv[Q];
    IMUTEXT_UNROLL
    for (int q = 0; q < Q; ++q) wv[q] = vld1q_f32(w + 4 * q);
    IMUTEXT_UNROLL
    for (int r = 0; r < MR; ++r) {
      const float xv = x[r * ldx + k];
      IMUTEXT_UNROLL
      for (int q = 0; q < Q; ++q) acc[r][q] = vfmaq_n_f32(acc[r][q], wv[q], xv);
    }
  }
  // Parked on the stack for the out-of-line epilogue.
  alignas(16) float out[MR][4 * Q];
  IMUTEXT_UNROLL
  for (int r = 0; r < MR; ++r) IMUTEXT_UNROLL
  for (int q = 0; q < Q; ++q) vst1q_f32(&out[r][4 * q], acc[r][q]);
  epilogue_neon(&out[0][0], MR, NV, y, ldy, e, cols);
}

template <int MR, int NV, bool PF>
struct Tile {
  static void run(int K, const float* x, int64_t ldx, const float* panel, float* y, int64_t ldy, Epilogue e, int cols) {
    tile<MR, NV, PF>(K, x, ldx, panel, y, ldy, e, cols);
  }
};

constexpr GemmVariant kVariants[] = {
    {"f32-gemm-5x16-neon", GemmIsa::kNeon, kMr, kNr, detail::gemm_panels<Tile, kMr, kNr, true>, true},
};

}  // namespace

namespace detail {
std::span<const GemmVariant> gemm_variants_neon() { return kVariants; }
}  // namespace detail

}  // namespace imutext
