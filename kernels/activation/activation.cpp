#include "kernels/activation/activation.h"

#include "kernels/common/registry.h"

#include <cmath>

namespace imutext {

float gelu_ref(float x) {
  const double d = x;
  return static_cast<float>(0.5 * d * (1.0 + std::erf(d * 0.70710678118654752440)));
}

float softplus_ref(float x) {
  if (x > 20.f) return x;
  return static_cast<float>(std::log1p(std::exp(static_cast<double>(x))));
}

float quick_gelu_ref(float x) {
  const double d = x;
  return static_cast<float>(d / (1.0 + std::exp(-1.702 * d)));
}

void gelu_ref(float* x, int n) {
  for (int i = 0; i < n; ++i) x[i] = gelu_ref(x[i]);
}

void quick_gelu_ref(float* x, int n) {
  for (int i = 0; i < n; ++i) x[i] = quick_gelu_ref(x[i]);
}

}  // namespace imutext

// ---------------------------------------------------------------------------------
// Fast paths: variants table and dispatch. The scalar variant is the references
// (double precision), with exp in double rounded to float.
#include <vector>

namespace imutext {
namespace {
void softplus_floor_scalar(float* x, int n, float floor) {
  for (int i = 0; i < n; ++i) x[i] = softplus_ref(x[i]) + floor;
}
void exp_scalar(const float* x, float* y, int n) {
  for (int i = 0; i < n; ++i) y[i] = static_cast<float>(std::exp(static_cast<double>(x[i])));
}
constexpr ActivationVariant kScalarVariants[] = {
    {"activation-scalar", Isa::kScalar, static_cast<void (*)(float*, int)>(&gelu_ref),
     static_cast<void (*)(float*, int)>(&quick_gelu_ref), &softplus_floor_scalar, &exp_scalar},
};
const ActivationVariant& best() {
  static const ActivationVariant* b = [] {
    for (const ActivationVariant& v : activation_variants())
      if (v.isa == best_isa()) return &v;
    return &kScalarVariants[0];
  }();
  return *b;
}
}  // namespace

std::span<const ActivationVariant> activation_variants() {
  static const std::vector<ActivationVariant> all = [] {
    std::vector<ActivationVariant> v;
    for (auto s : {detail::activation_variants_avx512(), detail::activation_variants_avx2(),
                   std::span<const ActivationVariant>(kScalarVariants)})
      v.insert(v.end(), s.begin(), s.end());
    return v;
  }();
  return all;
}

void gelu(float* x, int n) { best().gelu(x, n); }
void quick_gelu(float* x, int n) { best().quick_gelu(x, n); }
void softplus_floor(float* x, int n, float floor) { best().softplus_floor(x, n, floor); }

const ActivationVariant& activation_variant(Isa isa) {
  static const ActivationVariant* v[3] = {&registry::variant_for(activation_variants(), Isa::kScalar, "activation"),
                                  &registry::variant_for(activation_variants(), Isa::kAvx2, "activation"),
                                  &registry::variant_for(activation_variants(), Isa::kAvx512, "activation")};
  return *v[static_cast<int>(isa)];
}

}  // namespace imutext
