#pragma once
// Element-wise activations: scalar references (PyTorch semantics), then the variants
// table and the in-place entry points the graph still calls.
#include <span>
#include <string_view>

#include "kernels/common/cpu.h"

namespace imutext {

// Exact GELU, x·Φ(x) = 0.5·x·(1 + erf(x/√2)), as nn.GELU() (approximate='none').
float gelu_ref(float x);
// F.softplus with beta 1, threshold 20: x when x > 20, else log1p(exp(x)).
float softplus_ref(float x);
// CLIP's QuickGELU: x·sigmoid(1.702·x).
float quick_gelu_ref(float x);

void gelu_ref(float* x, int n);
void quick_gelu_ref(float* x, int n);

// Variants: in place, any n ≥ 0, no allocation. GELU is the vector erfc-based GELU of
// kernels/common/vmath.h (the GEMM epilogue's), |err| ≤ 1e-6 absolute; erf is its
// erf. quick_gelu and softplus use the vector exp of kernels/common/vmath.h. The error
// bounds are stated and asserted in tests/kernels/activation/test_activation.cpp. NaN passes through all.
struct ActivationVariant {
  std::string_view name;  // "f32-vact-avx512"
  Isa isa;
  void (*gelu)(float* x, int n);
  void (*quick_gelu)(float* x, int n);
  void (*softplus_floor)(float* x, int n, float floor);  // x = softplus(x) (beta 1, threshold 20) + floor
  void (*exp)(const float* x, float* y, int n);          // the vector exp itself (for tests)
  void (*erf)(float* x, int n);                          // the GELU's erf (for tests)
  bool supported() const { return isa_supported(isa); }
};
std::span<const ActivationVariant> activation_variants();
// The variant of `isa` a compiled model runs (kernels/common/registry.h).
const ActivationVariant& activation_variant(Isa isa);

namespace detail {
std::span<const ActivationVariant> activation_variants_avx512();  // activation_avx512.cpp
std::span<const ActivationVariant> activation_variants_avx2();    // activation_avx2.cpp
std::span<const ActivationVariant> activation_variants_neon();    // activation_neon.cpp (AArch64)
std::span<const ActivationVariant> activation_variants_wasm();    // activation_wasm.cpp (Emscripten)
}  // namespace detail

}  // namespace imutext
