#include "kernels/activation/activation.h"

#include <cmath>

#include "kernels/common/registry.h"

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
// (double precision), with exp and erf in double rounded to float.
namespace imutext {
namespace {
void softplus_floor_scalar(float* x, int n, float floor) {
  for (int i = 0; i < n; ++i) x[i] = softplus_ref(x[i]) + floor;
}
void exp_scalar(const float* x, float* y, int n) {
  for (int i = 0; i < n; ++i) y[i] = static_cast<float>(std::exp(static_cast<double>(x[i])));
}
void erf_scalar(float* x, int n) {
  for (int i = 0; i < n; ++i) x[i] = static_cast<float>(std::erf(static_cast<double>(x[i])));
}
constexpr ActivationVariant kScalarVariants[] = {
    {"f32-vact-scalar", Isa::kScalar, static_cast<void (*)(float*, int)>(&gelu_ref),
     static_cast<void (*)(float*, int)>(&quick_gelu_ref), &softplus_floor_scalar, &exp_scalar, &erf_scalar},
};
}  // namespace

std::span<const ActivationVariant> activation_variants() {
  return registry::join<ActivationVariant>({IMUTEXT_ISA_TABLES(activation_variants) kScalarVariants});
}

const ActivationVariant& activation_variant(Isa isa) {
  return registry::variant_cached(activation_variants(), isa, "activation");
}

}  // namespace imutext
