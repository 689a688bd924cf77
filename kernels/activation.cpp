#include "kernels/activation.h"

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
