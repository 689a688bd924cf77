#include "kernels/softmax/softmax.h"

#include "kernels/common/registry.h"

#include <cmath>
#include <limits>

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
// Fast path: variants table and dispatch.
#include <vector>

#include "kernels/common/eltwise_impl.h"

namespace imutext {
namespace {
constexpr SoftmaxVariant kScalarVariants[] = {
    {"softmax-2pass-scalar", Isa::kScalar, &vec::softmax_t<vec::VecScalar>},
};
}  // namespace

std::span<const SoftmaxVariant> softmax_variants() {
  static const std::vector<SoftmaxVariant> all = [] {
    std::vector<SoftmaxVariant> v;
    for (auto s : {detail::softmax_variants_avx512(), detail::softmax_variants_avx2(),
                   std::span<const SoftmaxVariant>(kScalarVariants)})
      v.insert(v.end(), s.begin(), s.end());
    return v;
  }();
  return all;
}

void softmax(float* x, int n) {
  static const SoftmaxFn fn = [] {
    for (const SoftmaxVariant& v : softmax_variants())
      if (v.isa == best_isa()) return v.run;
    return kScalarVariants[0].run;
  }();
  fn(x, n);
}

const SoftmaxVariant& softmax_variant(Isa isa) {
  static const SoftmaxVariant* v[3] = {&registry::variant_for(softmax_variants(), Isa::kScalar, "softmax"),
                                  &registry::variant_for(softmax_variants(), Isa::kAvx2, "softmax"),
                                  &registry::variant_for(softmax_variants(), Isa::kAvx512, "softmax")};
  return *v[static_cast<int>(isa)];
}

}  // namespace imutext
