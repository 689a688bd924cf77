// int8 GEMM on AVX512-VNNI: vpdpbusd multiplies 64 uint8 by 64 int8 and adds each four
// products into one of 16 int32 lanes, so one instruction is 64 multiply-adds on a
// quarter of the float32 weight bytes. gemm.h's int8 panels hold four k steps of a
// column in a 32-bit word, the operand vpdpbusd wants; x comes quantized per row as
// uint8 q_x + 128 (I8Form::kU8; vpdpbusd has no signed-by-signed form), and every sum
// starts at −128·colsum to take the offset back, exactly (the VNNI tile of
// gemm_i8_tile.h). The tile is the f32 one's (MR×32, two zmm per row, 24 accumulators
// for MR = 12): per group two weight loads, per row one broadcast of x's word (a {1to16}
// memory operand) and two vpdpbusd.
// Then SPEC §11's dequantization, bias and the shared AVX-512 epilogue. Compiled with
// -mavx512vnni on top of the AVX-512 flags; entered only when
// has_ext(CpuExt::kAvx512Vnni) (GemmVariant::supported).
// clang-format off
#include "kernels/common/avx512_unit.h"  // first: its pragmas cover the whole unit
// clang-format on
#include <immintrin.h>

#include <algorithm>
#include <bit>

#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_avx512_tile.h"
#include "kernels/gemm/gemm_driver.h"
#include "kernels/gemm/gemm_i8_tile.h"

namespace imutext {
namespace {

// Software prefetch distance in words, 8 KB ahead, as the f32 and bf16 tiles (a panel
// row of int8 groups is 128 bytes too: two lines).
constexpr int kPrefetch = 2048;

// The int8 tile's op set (gemm_i8_tile.h): vpdpbusd on zmm.
struct Avx512Vnni {
  using I = __m512i;
  static constexpr int kLanes = 16, kNr = 2 * kLanes;  // two zmm a row
  static I start(const float* panel, int v) {          // −128·colsum
    const __m512i sum = _mm512_load_si512(panel + 2 * kNr + 16 * v);
    return _mm512_sub_epi32(_mm512_setzero_si512(), _mm512_slli_epi32(sum, 7));
  }
  static I load(const uint32_t* w) { return _mm512_load_si512(w); }
  static I bcast(const uint32_t* p) { return _mm512_set1_epi32(static_cast<int>(*p)); }
  // By inline asm: GCC 12 gives the intrinsic's destination the register class of the
  // VEX (AVX-VNNI) form, zmm0–15 only, so 24 accumulators did not fit and it copied and
  // spilled sums on every group (seen in the disassembly); here the destination may be
  // any of zmm0–31.
  static I dot(I acc, I u8, I s8) {
    __asm__("vpdpbusd %2, %1, %0" : "+v"(acc) : "v"(u8), "v"(s8));
    return acc;
  }
  static void prefetch(const uint32_t* w) { avx512::prefetch_panel_row(w, kPrefetch); }
  // SPEC §11's dequantization and the epilogue, in registers (gemm_vec.h)
  template <int MR, int NV>
  static void end(const I (&acc)[MR][NV], const uint32_t* x, int64_t ldx, const float* panel, float* y, int64_t ldy,
                  Epilogue e, int cols) {
    detail::i8_tile_end<vec::VecAvx512, true>(acc, x, ldx, panel, kNr, y, ldy, e, cols);
  }
};
using Ops = Avx512Vnni;
template <int MR, int NV, bool PF>
using VnniTile = detail::I8Tiles<Ops>::Tile<MR, NV, PF>;

// 16 values to 16 bytes: rne(v·inv) clamped to ±127 (+128 for kU8), by vpmovdb.
template <I8Form F>
inline __m128i quantize16(__m512 v, __m512 inv) {
  __m512i q = _mm512_cvtps_epi32(_mm512_mul_ps(v, inv));
  q = _mm512_min_epi32(_mm512_max_epi32(q, _mm512_set1_epi32(-127)), _mm512_set1_epi32(127));
  if constexpr (F == I8Form::kU8) q = _mm512_add_epi32(q, _mm512_set1_epi32(128));
  return _mm512_cvtepi32_epi8(q);
}
template <I8Form F>
void quantize_rows_16(const float* x, int rows, int64_t ldx, uint32_t* dst);
// SPEC §11 quantization of rows of x into I8Form F (kU8 or kS8), 64 or 16 floats at a
// time: the absolute maximum (exact in any order), then rne by vcvtps2dq (the default
// rounding, nearest even, as std::nearbyint), the clamp and the packs; bit for bit
// i8_quantize_rows_ref. Rows go in blocks of 16 so that their scales and reciprocals
// come from two vector divisions (correctly rounded, as the scalar ones) instead of two
// scalar divisions a row, which bound the short rows (K = 16: a row is one vector); a
// long row's maximum runs on four accumulators, not one chain of dependent vmaxps.
template <I8Form F>
void quantize_rows(const float* x, int rows, int64_t ldx, int K, uint32_t* dst) {
  static_assert(F != I8Form::kS16, "the int16 form is AVX2's");
  if (K == 16) return quantize_rows_16<F>(x, rows, ldx, dst);
  const int bytes = 4 * ((K + 3) / 4), words = i8_row_words(K, F), k16 = K / 16 * 16, k64 = K / 64 * 64;
  const __mmask16 tail = avx512::lanes(K - k16);
  const auto q8 = [](__m512 v, __m512 iv) { return quantize16<F>(v, iv); };
  // 64 floats to 64 bytes: vpackssdw and vpacksswb saturate to int8 (the clamp to 127,
  // and every int32 below −128 lands on −128, then −127 by vpmaxsb: clamp(q, −127, 127)
  // as q8 has it), one vpermd puts the four vectors' bytes back in order, and kU8's +128
  // is a byte xor (q ^ 0x80 = q + 128 for int8 q): 5 vector ops for 64 values where q8
  // spends 6 per 16 (vpmovdb is two)
  const __m512i order = _mm512_setr_epi32(0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15);
  const __m512i lo8 = _mm512_set1_epi8(-127), off8 = _mm512_set1_epi8(static_cast<char>(0x80));
  const auto q64 = [&](const float* v, __m512 iv) {
    const auto c = [&](int j) { return _mm512_cvtps_epi32(_mm512_mul_ps(_mm512_loadu_ps(v + 16 * j), iv)); };
    // per 128-bit lane L: bytes 4L..4L+3 of vectors 0, 1, 2, 3, in that order
    const __m512i b = _mm512_packs_epi16(_mm512_packs_epi32(c(0), c(1)), _mm512_packs_epi32(c(2), c(3)));
    __m512i q = _mm512_max_epi8(_mm512_permutexvar_epi32(order, b), lo8);
    if constexpr (F == I8Form::kU8) q = _mm512_xor_si512(q, off8);
    return q;
  };
  const auto absmax = [&](const float* r) {
    // whole vectors unmasked, the tail once with a mask (loaded as 0 past K: q = 0)
    __m512 m = _mm512_abs_ps(_mm512_maskz_loadu_ps(tail, r + k16));
    if (k64 > 0) {
      __m512 m1 = _mm512_setzero_ps(), m2 = m1, m3 = m1;
      for (int k = 0; k < k64; k += 64) {
        m = _mm512_max_ps(m, _mm512_abs_ps(_mm512_loadu_ps(r + k)));
        m1 = _mm512_max_ps(m1, _mm512_abs_ps(_mm512_loadu_ps(r + k + 16)));
        m2 = _mm512_max_ps(m2, _mm512_abs_ps(_mm512_loadu_ps(r + k + 32)));
        m3 = _mm512_max_ps(m3, _mm512_abs_ps(_mm512_loadu_ps(r + k + 48)));
      }
      m = _mm512_max_ps(_mm512_max_ps(m, m1), _mm512_max_ps(m2, m3));
    }
    for (int k = k64; k < k16; k += 16) m = _mm512_max_ps(m, _mm512_abs_ps(_mm512_loadu_ps(r + k)));
    return _mm512_reduce_max_ps(m);
  };
  alignas(64) float amax[16], scale[16], inv[16];
  for (int r0 = 0; r0 < rows; r0 += 16) {
    const int n = std::min(16, rows - r0);
    for (int i = 0; i < n; ++i) amax[i] = absmax(x + (r0 + i) * ldx);
    const __mmask16 live = avx512::lanes(n);
    const __m512 a = _mm512_maskz_load_ps(live, amax);
    const __mmask16 nz = _mm512_cmp_ps_mask(a, _mm512_setzero_ps(), _CMP_NEQ_OQ) & live;
    const __m512 c127 = _mm512_set1_ps(127.f);
    _mm512_store_ps(scale, _mm512_maskz_div_ps(nz, a, c127));  // a = 0: scale 0, inv 0 (every q is 0)
    _mm512_store_ps(inv, _mm512_maskz_div_ps(nz, c127, a));
    for (int i = 0; i < n; ++i) {
      const float* xr = x + (r0 + i) * ldx;
      uint32_t* d = dst + static_cast<int64_t>(r0 + i) * words;
      d[0] = std::bit_cast<uint32_t>(scale[i]);
      auto* out = reinterpret_cast<char*>(d + 1);
      const __m512 iv = _mm512_set1_ps(inv[i]);
      int k = 0;
      for (; k < k64; k += 64) _mm512_storeu_si512(out + k, q64(xr + k, iv));
      for (; k < k16; k += 16) _mm_storeu_si128(reinterpret_cast<__m128i*>(out + k), q8(_mm512_loadu_ps(xr + k), iv));
      if (k16 < bytes)
        _mm_mask_storeu_epi8(out + k16, avx512::lanes(bytes - k16), q8(_mm512_maskz_loadu_ps(tail, xr + k16), iv));
    }
  }
}

// K = 16 (the sensor tokens' width): a row is one vector, so the row loop is written
// out for it with no inner loops, tails or masks; the same steps and bits.
template <I8Form F>
void quantize_rows_16(const float* x, int rows, int64_t ldx, uint32_t* dst) {
  constexpr int kWords = 5;  // i8_row_words(16, F)
  const __m512 c127 = _mm512_set1_ps(127.f);
  alignas(64) float scale[16], inv[16];
  for (int r0 = 0; r0 < rows; r0 += 16) {
    const int n = std::min(16, rows - r0);
    const float* xr = x + r0 * ldx;
    float m[16];
#pragma GCC unroll 16
    for (int i = 0; i < 16; ++i)
      m[i] = i < n ? _mm512_reduce_max_ps(_mm512_abs_ps(_mm512_loadu_ps(xr + i * ldx))) : 0.f;
    const __m512 a = _mm512_setr_ps(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10], m[11], m[12],
                                    m[13], m[14], m[15]);
    const __mmask16 nz = _mm512_cmp_ps_mask(a, _mm512_setzero_ps(), _CMP_NEQ_OQ);
    _mm512_store_ps(scale, _mm512_maskz_div_ps(nz, a, c127));
    _mm512_store_ps(inv, _mm512_maskz_div_ps(nz, c127, a));
    uint32_t* d = dst + static_cast<int64_t>(r0) * kWords;
#pragma GCC unroll 16
    for (int i = 0; i < 16; ++i) {
      if (i >= n) break;
      d[i * kWords] = std::bit_cast<uint32_t>(scale[i]);
      _mm_storeu_si128(reinterpret_cast<__m128i*>(d + i * kWords + 1),
                       quantize16<F>(_mm512_loadu_ps(xr + i * ldx), _mm512_set1_ps(inv[i])));
    }
  }
}

constexpr GemmVariant kVariants[] = {
    {"i8-gemm-12x32-avx512vnni", Isa::kAvx512, 12, Ops::kNr,
     detail::gemm_panels_i8<VnniTile, 12, Ops::kNr, true, quantize_rows<I8Form::kU8>, I8Form::kU8>, true,
     GemmType::kInt8, CpuExt::kAvx512Vnni, quantize_rows<I8Form::kU8>, I8Form::kU8,
     detail::gemm_panels_i8_quantized<VnniTile, 12, Ops::kNr, true>},
};

}  // namespace

namespace detail {
std::span<const GemmVariant> gemm_variants_avx512vnni() { return kVariants; }
}  // namespace detail

}  // namespace imutext
