#pragma once
// LayerNorm over the last axis (nn.LayerNorm, biased variance, affine).
//
//   layernorm_ref          the scalar oracle (double)
//   layernorm_variants()   every variant (scalar, avx2, avx512, neon), for tests and benchmarks
//   layernorm_variant(isa) the one a compiled model runs for `isa`
#include <span>
#include <string_view>

#include "kernels/common/cpu.h"

namespace imutext {

// y[r, :] = (x[r, :] − mean) / sqrt(var + eps) · gamma + beta for each of `rows`
// rows of width `dim`. Two-pass (mean, then centred variance) in double.
// x and y may alias.
void layernorm_ref(const float* x, int rows, int dim, int ldx, const float* gamma, const float* beta, float eps,
                   float* y, int ldy);

// A variant: same contract as layernorm_ref, computed two-pass (mean, then centred
// variance) in float, per row. x and y may alias exactly (ldx == ldy); rows are
// independent, so threads split by rows. No allocation.

using LayerNormFn = void (*)(const float* x, int rows, int dim, int ldx, const float* gamma, const float* beta,
                             float eps, float* y, int ldy);
struct LayerNormVariant {
  std::string_view name;  // "f32-layernorm-2pass-avx512"
  Isa isa;
  LayerNormFn run;
  bool supported() const { return isa_supported(isa); }
};
std::span<const LayerNormVariant> layernorm_variants();
// The variant of `isa` a compiled model runs (kernels/common/registry.h).
const LayerNormVariant& layernorm_variant(Isa isa);

namespace detail {
std::span<const LayerNormVariant> layernorm_variants_avx512();  // layernorm_avx512.cpp
std::span<const LayerNormVariant> layernorm_variants_avx2();    // layernorm_avx2.cpp
std::span<const LayerNormVariant> layernorm_variants_neon();    // layernorm_neon.cpp (AArch64)
std::span<const LayerNormVariant> layernorm_variants_wasm();    // layernorm_wasm.cpp (Emscripten)
}  // namespace detail

}  // namespace imutext
