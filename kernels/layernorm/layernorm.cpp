#include "kernels/layernorm/layernorm.h"

#include "kernels/common/registry.h"

#include <cmath>
#include <cstdint>

namespace imutext {

void layernorm_ref(const float* x, int rows, int dim, int ldx, const float* gamma,
                   const float* beta, float eps, float* y, int ldy) {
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
    for (int i = 0; i < dim; ++i)
      yr[i] = static_cast<float>((xr[i] - mean) * inv * gamma[i] + beta[i]);
  }
}

}  // namespace imutext

// ---------------------------------------------------------------------------------
// Fast path: variants table and dispatch.
#include <array>
#include <vector>

#include "kernels/common/eltwise_impl.h"

namespace imutext {
namespace {
constexpr LayerNormVariant kScalarVariants[] = {
    {"layernorm-2pass-scalar", Isa::kScalar, &vec::layernorm_t<vec::VecScalar>},
};
}  // namespace

std::span<const LayerNormVariant> layernorm_variants() {
  static const std::vector<LayerNormVariant> all = [] {
    std::vector<LayerNormVariant> v;
    for (auto s : {detail::layernorm_variants_avx512(), detail::layernorm_variants_avx2(),
                   std::span<const LayerNormVariant>(kScalarVariants)})
      v.insert(v.end(), s.begin(), s.end());
    return v;
  }();
  return all;
}

void layernorm(const float* x, int rows, int dim, int ldx, const float* gamma, const float* beta,
               float eps, float* y, int ldy) {
  static const LayerNormFn fn = [] {
    for (const LayerNormVariant& v : layernorm_variants())
      if (v.isa == best_isa()) return v.run;
    return kScalarVariants[0].run;
  }();
  fn(x, rows, dim, ldx, gamma, beta, eps, y, ldy);
}

const LayerNormVariant& layernorm_variant(Isa isa) {
  static const LayerNormVariant* v[3] = {&registry::variant_for(layernorm_variants(), Isa::kScalar, "layernorm"),
                                  &registry::variant_for(layernorm_variants(), Isa::kAvx2, "layernorm"),
                                  &registry::variant_for(layernorm_variants(), Isa::kAvx512, "layernorm")};
  return *v[static_cast<int>(isa)];
}

}  // namespace imutext
