#pragma once
// What the AVX2 GEMM tiles share (gemm_avx2.cpp: f32, bf16, int8 by vpmaddwd;
// gemm_avx2vnni.cpp: int8 by AVX-VNNI): the N-tail mask, the int8 tiles' end and the
// SPEC §11 quantizer; the epilogue is gemm_vec.h's. Only
// those units include it. Internal linkage (an unnamed namespace): each unit keeps the
// copy its own flags compiled, so the linker cannot hand the plain AVX2 unit an
// AVX-VNNI one.
#include <immintrin.h>

#include <algorithm>
#include <cstdint>

#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_vec.h"

namespace imutext::avx2 {
namespace {

// lanes [0, n) set, n clamped to [0, 8]
inline __m256i lane_mask(int n) {
  const __m256i idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(std::clamp(n, 0, 8)), idx);
}

// The int8 tiles' end (SPEC §11): the sums parked on the stack, then dequantized and
// the epilogue out of line (gemm_vec.h): dequantized in registers next to the K loop,
// the scales and biases crowded the 16 ymm and GCC stored sums to the stack on every
// group (seen in the disassembly).
template <int MR, int NV>
inline void store_i8(const __m256i (&acc)[MR][NV], const uint32_t* x, int64_t ldx, const float* panel, float* y,
                     int64_t ldy, Epilogue e, int cols) {
  static_assert(MR * NV * 8 <= detail::kI8ParkedFloats, "i8_epilogue_rows's buffer");
  alignas(32) int32_t parked[MR][NV][8];
  for (int r = 0; r < MR; ++r)
    for (int v = 0; v < NV; ++v) _mm256_store_si256(reinterpret_cast<__m256i*>(parked[r][v]), acc[r][v]);
  detail::i8_epilogue_rows<vec::VecAvx2>(&parked[0][0][0], MR, 8 * NV, x, ldx, panel, 16, y, ldy, e, cols);
}

// SPEC §11 quantization of rows of x into gemm.h's I8Form F, 8 floats at a time: the
// absolute maximum (exact in any order; a long row's on two accumulators), then rne by
// vcvtps2dq (the default rounding, nearest even, as std::nearbyint) and the clamp; bit
// for bit i8_quantize_rows_ref. Rows go in blocks of 8 so that their scales and
// reciprocals come from two vector divisions (correctly rounded, as i8_row_scale's)
// instead of two scalar divisions a row, which bound the short rows (as AVX-512's).
template <I8Form F>
void quantize_rows(const float* x, int rows, int64_t ldx, int K, uint32_t* dst) {
  const int groups = (K + 3) / 4, words = i8_row_words(K, F), k8 = K / 8 * 8, k16 = K / 16 * 16;
  const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7FFFFFFF));
  const __m256i lo = _mm256_set1_epi32(-127), hi = _mm256_set1_epi32(127), off = _mm256_set1_epi32(128);
  // kS16: int16 q0..q7 to (q0, q2, q1, q3, q4, q6, q5, q7)
  const __m128i s16 = _mm_setr_epi8(0, 1, 4, 5, 2, 3, 6, 7, 8, 9, 12, 13, 10, 11, 14, 15);
  // whole vectors by plain loads, the tail by a masked one (0 past K: q = 0)
  const __m256i tail = lane_mask(K - k8);
  const auto absmax = [&](const float* r) {
    __m256 m = _mm256_and_ps(_mm256_maskload_ps(r + k8, tail), abs_mask), m1 = _mm256_setzero_ps();
    for (int k = 0; k < k16; k += 16) {
      m = _mm256_max_ps(m, _mm256_and_ps(_mm256_loadu_ps(r + k), abs_mask));
      m1 = _mm256_max_ps(m1, _mm256_and_ps(_mm256_loadu_ps(r + k + 8), abs_mask));
    }
    if (k16 < k8) m = _mm256_max_ps(m, _mm256_and_ps(_mm256_loadu_ps(r + k16), abs_mask));
    m = _mm256_max_ps(m, m1);
    __m128 m4 = _mm_max_ps(_mm256_castps256_ps128(m), _mm256_extractf128_ps(m, 1));
    m4 = _mm_max_ps(m4, _mm_movehl_ps(m4, m4));
    m4 = _mm_max_ss(m4, _mm_shuffle_ps(m4, m4, 1));
    return _mm_cvtss_f32(m4);
  };
  alignas(32) float scale[8], inv[8];
  for (int r0 = 0; r0 < rows; r0 += 8) {
    const int n = std::min(8, rows - r0);
    float m[8];
#pragma GCC unroll 8
    for (int i = 0; i < 8; ++i) m[i] = i < n ? absmax(x + (r0 + i) * ldx) : 0.f;
    // the maxima joined in registers: eight scalar stores read back as one vector would
    // wait for store forwarding, which cannot merge them
    const __m256 a = _mm256_setr_ps(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7]), c127 = _mm256_set1_ps(127.f);
    _mm256_store_ps(scale, _mm256_div_ps(a, c127));  // a = 0: scale 0
    _mm256_store_ps(inv, _mm256_and_ps(_mm256_div_ps(c127, a), _mm256_cmp_ps(a, _mm256_setzero_ps(), _CMP_NEQ_OQ)));
    for (int i = 0; i < n; ++i) {
      const float* xr = x + (r0 + i) * ldx;
      uint32_t* d = dst + static_cast<int64_t>(r0 + i) * words;
      d[0] = std::bit_cast<uint32_t>(scale[i]);
      auto* out = reinterpret_cast<char*>(d + 1);
      const __m256 iv = _mm256_set1_ps(inv[i]);
      for (int k = 0; k < 4 * groups; k += 8) {
        const __m256 v = k < k8 ? _mm256_loadu_ps(xr + k) : _mm256_maskload_ps(xr + k, tail);
        __m256i q = _mm256_cvtps_epi32(_mm256_mul_ps(v, iv));
        q = _mm256_min_epi32(_mm256_max_epi32(q, lo), hi);
        if constexpr (F == I8Form::kU8) q = _mm256_add_epi32(q, off);
        const __m128i q16 = _mm_packs_epi32(_mm256_castsi256_si128(q), _mm256_extracti128_si256(q, 1));
        const bool two = 4 * groups - k >= 8;  // two groups left, or one
        if constexpr (F == I8Form::kS16) {
          const __m128i t = _mm_shuffle_epi8(q16, s16);
          if (two)
            _mm_storeu_si128(reinterpret_cast<__m128i*>(out + 2 * k), t);
          else
            _mm_storel_epi64(reinterpret_cast<__m128i*>(out + 2 * k), t);
        } else {
          const __m128i b = F == I8Form::kU8 ? _mm_packus_epi16(q16, q16) : _mm_packs_epi16(q16, q16);
          if (two)
            _mm_storel_epi64(reinterpret_cast<__m128i*>(out + k), b);
          else
            _mm_storeu_si32(out + k, b);
        }
      }
    }
  }
}

}  // namespace
}  // namespace imutext::avx2
