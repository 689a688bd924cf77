#include "kernels/layernorm/layernorm.h"

#include <cmath>
#include <cstdint>

#include "kernels/common/registry.h"

namespace imutext {

void layernorm_ref(const float* x, int rows, int dim, int ldx, const float* gamma, const float* beta, float eps,
                   float* y, int ldy) {
  for (int r = 0; r < rows; ++r) {
    const float* xr = x + static_cast<int64_t>(r) * ldx;
    float* yr = y + static_cast<int64_t>(r) * ldy;
    double mean = 0.0;
    for (int i = 0; i < dim; ++i) mean += xr[i];
    mean /= dim;
    double var = 0.0;
    for (int i = 0; i < dim; ++i) var += (xr[i] - mean) * (xr[i] - mean);
    var /= dim;
    const double inv = 1.0 / std::sqrt(var + eps);
    for (int i = 0; i < dim; ++i) yr[i] = static_cast<float>((xr[i] - mean) * inv * gamma[i] + beta[i]);
  }
}

}  // namespace imutext

// ---------------------------------------------------------------------------------
// Fast path: variants table and dispatch.
#include "kernels/layernorm/layernorm_impl.h"

namespace imutext {
namespace {
constexpr LayerNormVariant kScalarVariants[] = {
    {"f32-layernorm-2pass-scalar", Isa::kScalar, &vec::layernorm_t<vec::VecScalar>},
};
}  // namespace

std::span<const LayerNormVariant> layernorm_variants() {
  return registry::join<LayerNormVariant>({IMUTEXT_ISA_TABLES(layernorm_variants) kScalarVariants});
}

const LayerNormVariant& layernorm_variant(Isa isa) {
  return registry::variant_cached(layernorm_variants(), isa, "layernorm");
}

}  // namespace imutext
