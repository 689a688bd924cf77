#include "kernels/common/vmath_avx2.h"

#include <cstring>

#include "kernels/activation/gelu_vec.h"

namespace imutext::detail {
namespace {
template <__m256 (*F)(__m256)>
void apply(const float* x, float* y, size_t n) {
  size_t i = 0;
  for (; i + 8 <= n; i += 8) _mm256_storeu_ps(y + i, F(_mm256_loadu_ps(x + i)));
  if (i < n) {
    float buf[8] = {};
    std::memcpy(buf, x + i, (n - i) * sizeof(float));
    _mm256_storeu_ps(buf, F(_mm256_loadu_ps(buf)));
    std::memcpy(y + i, buf, (n - i) * sizeof(float));
  }
}
}  // namespace

void gelu_avx2(const float* x, float* y, size_t n) { apply<imutext::gelu_avx2>(x, y, n); }
void erf_avx2(const float* x, float* y, size_t n) { apply<imutext::erf_avx2>(x, y, n); }

}  // namespace imutext::detail
