#pragma once
// Softmax over a row, in place. Entries equal to −inf are excluded (weight exactly 0);
// a row with every entry excluded becomes all zeros rather than NaN.
#include <span>
#include <string_view>

#include "kernels/common/cpu.h"

namespace imutext {

void softmax_ref(float* x, int n);

// Variants (SoftmaxVariant::run): same contract as softmax_ref. Two passes: max, then
// exp-store-and-sum fused; then a scale by 1/sum. The exp is the vector exp of
// kernels/common/vmath.h (≈ 1.5 ulp). −inf entries get exactly 0; all −inf → zeros.
// Any n ≥ 0. No implicit entry point: callers resolve softmax_variant(isa) once.
using SoftmaxFn = void (*)(float* x, int n);
struct SoftmaxVariant {
  std::string_view name;  // "f32-softmax-2pass-avx512"
  Isa isa;
  SoftmaxFn run;
  bool supported() const { return isa_supported(isa); }
};
std::span<const SoftmaxVariant> softmax_variants();
// The variant of `isa` a compiled model runs (kernels/common/registry.h).
const SoftmaxVariant& softmax_variant(Isa isa);

namespace detail {
std::span<const SoftmaxVariant> softmax_variants_avx512();
std::span<const SoftmaxVariant> softmax_variants_avx2();
std::span<const SoftmaxVariant> softmax_variants_neon();  // softmax_neon.cpp (AArch64)
std::span<const SoftmaxVariant> softmax_variants_wasm();  // softmax_wasm.cpp (Emscripten)
}  // namespace detail

}  // namespace imutext
