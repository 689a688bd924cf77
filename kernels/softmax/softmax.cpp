#include "kernels/softmax/softmax.h"

#include <cmath>
#include <limits>

#include "kernels/common/registry.h"

namespace imutext {

void softmax_ref(float* x, int n) {
  float mx = -std::numeric_limits<float>::infinity();
  for (int i = 0; i < n; ++i) mx = x[i] > mx ? x[i] : mx;
  if (mx == -std::numeric_limits<float>::infinity()) {
    for (int i = 0; i < n; ++i) x[i] = 0.f;
    return;
  }
  double sum = 0.0;
  for (int i = 0; i < n; ++i) {
    const double e = std::exp(static_cast<double>(x[i]) - mx);
    x[i] = static_cast<float>(e);
    sum += e;
  }
  const double inv = 1.0 / sum;
  for (int i = 0; i < n; ++i) x[i] = static_cast<float>(x[i] * inv);
}

}  // namespace imutext

// ---------------------------------------------------------------------------------
// Fast path: variants table and lookup.
#include "kernels/softmax/softmax_impl.h"

namespace imutext {
namespace {
constexpr SoftmaxVariant kScalarVariants[] = {
    {"f32-softmax-2pass-scalar", Isa::kScalar, &vec::softmax_t<vec::VecScalar>},
};
}  // namespace

std::span<const SoftmaxVariant> softmax_variants() {
  return registry::join<SoftmaxVariant>({IMUTEXT_ISA_TABLES(softmax_variants) kScalarVariants});
}

const SoftmaxVariant& softmax_variant(Isa isa) { return registry::variant_cached(softmax_variants(), isa, "softmax"); }

}  // namespace imutext
