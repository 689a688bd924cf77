// SHA-256 compression with the x86 SHA extensions: the x86-only part of sha256.cpp,
// compiled on x86-64 builds only (CMakeLists.txt: *_x86.cpp).
#include <cpuid.h>
#include <immintrin.h>

#include <array>
#include <cstddef>
#include <cstdint>

namespace imutext::detail {

extern const std::array<uint32_t, 64> kSha256Round;  // sha256.cpp

bool sha_ni_supported() {
  static const bool yes = [] {
    unsigned a, b, c, d;
    // CPUID leaf 7: EBX bit 29 = SHA; the code also needs SSSE3/SSE4.1 (leaf 1 ECX 9, 19).
    if (!__get_cpuid_count(7, 0, &a, &b, &c, &d) || !(b & (1u << 29))) return false;
    if (!__get_cpuid(1, &a, &b, &c, &d)) return false;
    return (c & (1u << 9)) && (c & (1u << 19));
  }();
  return yes;
}

// The x86 SHA extensions (Intel SHA-NI; AMD since Zen). sha256rnds2 does two rounds on
// the state held as ABEF | CDGH (two xmm), taking W+K for those rounds in the low 64
// bits of its third operand; sha256msg1/msg2 compute the message schedule four words
// at a time: W[i] = σ1(W[i-2]) + W[i-7] + σ0(W[i-15]) + W[i-16].
__attribute__((target("sha,sse4.1"))) void sha256_blocks_shani(std::array<uint32_t, 8>& h, const uint8_t* p, size_t n) {
  const __m128i bswap = _mm_set_epi64x(0x0c0d0e0f08090a0bLL, 0x0405060700010203LL);  // big-endian words
  __m128i dcba = _mm_loadu_si128(reinterpret_cast<const __m128i*>(&h[0]));           // lanes a b c d
  __m128i hgfe = _mm_loadu_si128(reinterpret_cast<const __m128i*>(&h[4]));           // lanes e f g h
  const __m128i cdab = _mm_shuffle_epi32(dcba, 0xB1);
  const __m128i efgh = _mm_shuffle_epi32(hgfe, 0x1B);
  __m128i abef = _mm_alignr_epi8(cdab, efgh, 8);
  __m128i cdgh = _mm_blend_epi16(efgh, cdab, 0xF0);
  for (; n > 0; --n, p += 64) {
    const __m128i abef0 = abef, cdgh0 = cdgh;
    __m128i w[4];  // W[4g .. 4g+4) for the last four groups g
    for (int g = 0; g < 16; ++g) {
      __m128i& x = w[g & 3];
      if (g < 4) {
        x = _mm_shuffle_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 16 * g)), bswap);
      } else {                                                                  // x holds W of group g-4 here
        const __m128i w7 = _mm_alignr_epi8(w[(g - 1) & 3], w[(g - 2) & 3], 4);  // W[4g-7 .. 4g-4]
        x = _mm_sha256msg2_epu32(_mm_add_epi32(_mm_sha256msg1_epu32(x, w[(g - 3) & 3]), w7), w[(g - 1) & 3]);
      }
      __m128i wk = _mm_add_epi32(x, _mm_loadu_si128(reinterpret_cast<const __m128i*>(&kSha256Round[4 * g])));
      cdgh = _mm_sha256rnds2_epu32(cdgh, abef, wk);
      wk = _mm_shuffle_epi32(wk, 0x0E);
      abef = _mm_sha256rnds2_epu32(abef, cdgh, wk);
    }
    abef = _mm_add_epi32(abef, abef0);
    cdgh = _mm_add_epi32(cdgh, cdgh0);
  }
  const __m128i feba = _mm_shuffle_epi32(abef, 0x1B);
  const __m128i dchg = _mm_shuffle_epi32(cdgh, 0xB1);
  dcba = _mm_blend_epi16(feba, dchg, 0xF0);
  hgfe = _mm_alignr_epi8(dchg, feba, 8);
  _mm_storeu_si128(reinterpret_cast<__m128i*>(&h[0]), dcba);
  _mm_storeu_si128(reinterpret_cast<__m128i*>(&h[4]), hgfe);
}

}  // namespace imutext::detail
