#include "kernels/activation/gelu_vec.h"

#include <cmath>

#include "kernels/activation/activation.h"

namespace imutext {

void gelu_vec(Isa isa, const float* x, float* y, size_t n) {
  switch (isa) {
    case Isa::kAvx512: return detail::gelu_avx512(x, y, n);
    case Isa::kAvx2: return detail::gelu_avx2(x, y, n);
    case Isa::kScalar: break;
  }
  for (size_t i = 0; i < n; ++i) y[i] = gelu_ref(x[i]);
}

void erf_vec(Isa isa, const float* x, float* y, size_t n) {
  switch (isa) {
    case Isa::kAvx512: return detail::erf_avx512(x, y, n);
    case Isa::kAvx2: return detail::erf_avx2(x, y, n);
    case Isa::kScalar: break;
  }
  for (size_t i = 0; i < n; ++i) y[i] = static_cast<float>(std::erf(static_cast<double>(x[i])));
}

}  // namespace imutext
