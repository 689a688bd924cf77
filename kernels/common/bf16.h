#pragma once
// bfloat16 as SPEC §10 defines its use: a float32 rounded to its upper 16 bits, round
// to nearest even. Scalar and plain C++, so that every target compiles it; the
// packing (weights, at load) and the scalar references use it, and the AVX512-BF16
// conversion instruction (vcvtne2ps2bf16) rounds the same way.
#include <bit>
#include <cstdint>

namespace imutext {

// The bf16 bits of x, round to nearest even. NaN stays a (quiet) NaN; ±Inf and values
// that round past the largest bf16 become ±Inf, as IEEE rounding does.
inline uint16_t bf16_bits(float x) {
  const uint32_t u = std::bit_cast<uint32_t>(x);
  if ((u & 0x7FFFFFFFu) > 0x7F800000u) return static_cast<uint16_t>((u >> 16) | 0x40u);  // NaN: keep it quiet
  return static_cast<uint16_t>((u + 0x7FFFu + ((u >> 16) & 1u)) >> 16);
}
inline float bf16_to_float(uint16_t h) { return std::bit_cast<float>(uint32_t{h} << 16); }
// x rounded to the nearest bf16, as a float.
inline float bf16_round(float x) { return bf16_to_float(bf16_bits(x)); }
// Two values as one 32-bit pair, the layout vdpbf16ps multiplies: lo in bits 0–15.
inline uint32_t bf16_pair(float lo, float hi) { return uint32_t{bf16_bits(lo)} | uint32_t{bf16_bits(hi)} << 16; }

}  // namespace imutext
