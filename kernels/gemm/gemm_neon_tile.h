#pragma once
// What the NEON GEMM tiles share (gemm_neon.cpp: f32, bf16, int8 by smull; and
// gemm_neondot.cpp: int8 by sdot): NR, the prefetch distance, the int8 tiles' op set
// (gemm_i8_tile.h) and the SPEC §11 quantizer; the epilogue and the dequantization are
// gemm_vec.h's. Only those units include it. Internal
// linkage (an unnamed namespace): each unit keeps the copy its own flags compiled, so the linker cannot hand the
// baseline unit one built for ARMv8.2 + dotprod.
#include <arm_neon.h>

#include <bit>
#include <cstdint>

#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_vec.h"

// The row, register and partial-sum loops of a tile are unrolled early, so that GCC's
// scalar replacement turns acc[][] into registers. Left to the late complete unroll
// (GCC 12, AArch64) the array stays in memory and every accumulator is stored to the
// stack on each k step (seen in the disassembly; tools/neon_report.py checks for it).
#define IMUTEXT_UNROLL _Pragma("GCC unroll 16")

namespace imutext::neon {
namespace {

constexpr int kNr = 16;  // NR of every NEON variant
// Software prefetch distance in floats (2 KB, 32 k steps), issued by the first row block
// of each panel, as on x86 (the weights are cold in the graph). Not tuned: no ARM core
// to measure on here; 2 KB is the distance measured best on x86 (bench/RESULTS.md).
constexpr int kPrefetch = 512;

// The NEON op set of the int8 tile (gemm_i8_tile.h) on q registers of 4 columns × 4 k
// steps, less the product: Dot::step(acc, w, x) adds each lane's four products (sdot in
// gemm_neondot.cpp, smull + addp + sadalp in gemm_neon.cpp). Both operands are signed
// (I8Form::kS8), so the sums start at 0; x's word is repeated by ld1r. The end: SPEC
// §11's dequantization in registers, then the parked epilogue (gemm_vec.h).
template <class Dot>
struct I8Ops {
  using I = int32x4_t;
  static constexpr int kLanes = 4, kNr = neon::kNr;
  static I start(const float*, int) { return vdupq_n_s32(0); }
  static int8x16_t load(const uint32_t* w) { return vreinterpretq_s8_u32(vld1q_u32(w)); }
  static int8x16_t bcast(const uint32_t* p) { return vreinterpretq_s8_u32(vld1q_dup_u32(p)); }
  static I dot(I acc, int8x16_t x, int8x16_t w) { return Dot::step(acc, w, x); }
  static void prefetch(const uint32_t* w) { __builtin_prefetch(w + kPrefetch, 0, 3); }
  template <int MR, int Q>
  static void end(const I (&acc)[MR][Q], const uint32_t* x, int64_t ldx, const float* panel, float* y, int64_t ldy,
                  Epilogue e, int cols) {
    detail::i8_tile_end<vec::VecNeon, false>(acc, x, ldx, panel, kNr, y, ldy, e, cols);
  }
};

// SPEC §11 quantization of rows of x into I8Form::kS8, 4 floats at a time: the absolute
// maximum (exact in any order), then rne by fcvtns (nearest, ties to even, as
// std::nearbyint), the clamp and saturating narrows; bit for bit i8_quantize_rows_ref.
// The last partial group of four goes through a zero-padded copy.
inline int8x8_t quantize8(float32x4_t a, float32x4_t b, float32x4_t inv) {
  const int32x4_t lo = vdupq_n_s32(-127), hi = vdupq_n_s32(127);
  const int32x4_t qa = vminq_s32(vmaxq_s32(vcvtnq_s32_f32(vmulq_f32(a, inv)), lo), hi);
  const int32x4_t qb = vminq_s32(vmaxq_s32(vcvtnq_s32_f32(vmulq_f32(b, inv)), lo), hi);
  return vqmovn_s16(vcombine_s16(vqmovn_s32(qa), vqmovn_s32(qb)));
}
void quantize_rows_s8(const float* x, int rows, int64_t ldx, int K, uint32_t* dst) {
  const int words = i8_row_words(K, I8Form::kS8), k4 = K / 4 * 4, k8 = K / 8 * 8;
  // Rows in blocks of 4: their scales and reciprocals from two vector divisions
  // (vdivq_f32, correctly rounded as i8_row_scale's) instead of two scalar ones a row;
  // a long row's maximum on two accumulators.
  const auto absmax = [&](const float* r) {
    float tail[4] = {0.f, 0.f, 0.f, 0.f};
    for (int k = k4; k < K; ++k) tail[k - k4] = r[k];
    float32x4_t m = vabsq_f32(vld1q_f32(tail)), m1 = vdupq_n_f32(0.f);
    for (int k = 0; k < k8; k += 8) {
      m = vmaxq_f32(m, vabsq_f32(vld1q_f32(r + k)));
      m1 = vmaxq_f32(m1, vabsq_f32(vld1q_f32(r + k + 4)));
    }
    if (k8 < k4) m = vmaxq_f32(m, vabsq_f32(vld1q_f32(r + k8)));
    return vmaxvq_f32(vmaxq_f32(m, m1));
  };
  alignas(16) float amax[4], scale[4], inv[4];
  for (int r0 = 0; r0 < rows; r0 += 4) {
    const int n = std::min(4, rows - r0);
    for (int i = 0; i < 4; ++i) amax[i] = i < n ? absmax(x + (r0 + i) * ldx) : 0.f;
    const float32x4_t a = vld1q_f32(amax), c127 = vdupq_n_f32(127.f);
    vst1q_f32(scale, vdivq_f32(a, c127));  // a = 0: scale 0
    const uint32x4_t nz = vmvnq_u32(vceqzq_f32(a));
    vst1q_f32(inv, vreinterpretq_f32_u32(vandq_u32(vreinterpretq_u32_f32(vdivq_f32(c127, a)), nz)));
    for (int j = 0; j < n; ++j) {
      const float* xr = x + (r0 + j) * ldx;
      uint32_t* d = dst + static_cast<int64_t>(r0 + j) * words;
      d[0] = std::bit_cast<uint32_t>(scale[j]);
      float tail[4] = {0.f, 0.f, 0.f, 0.f};
      for (int k = k4; k < K; ++k) tail[k - k4] = xr[k];
      auto* out = reinterpret_cast<int8_t*>(d + 1);
      const float32x4_t iv = vdupq_n_f32(inv[j]);
      int k = 0;
      for (; k + 8 <= k4; k += 8) vst1_s8(out + k, quantize8(vld1q_f32(xr + k), vld1q_f32(xr + k + 4), iv));
      const float32x4_t last = k + 4 <= k4 ? vld1q_f32(xr + k) : vld1q_f32(tail);
      int8_t t[8];
      vst1_s8(t, quantize8(last, vld1q_f32(tail), iv));
      for (int i = 0; k + i < 4 * ((K + 3) / 4); ++i) out[k + i] = t[i];
    }
  }
}

}  // namespace
}  // namespace imutext::neon
