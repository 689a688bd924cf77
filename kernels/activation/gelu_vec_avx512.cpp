#include "kernels/common/vmath_avx512.h"

#include "kernels/activation/gelu_vec.h"

namespace imutext::detail {
namespace {
template <__m512 (*F)(__m512)>
void apply(const float* x, float* y, size_t n) {
  size_t i = 0;
  for (; i + 16 <= n; i += 16) _mm512_storeu_ps(y + i, F(_mm512_loadu_ps(x + i)));
  if (i < n) {  // masked tail (AVX-512 masks; no xsimd equivalent)
    const __mmask16 m = static_cast<__mmask16>((1u << (n - i)) - 1);
    _mm512_mask_storeu_ps(y + i, m, F(_mm512_maskz_loadu_ps(m, x + i)));
  }
}
}  // namespace

void gelu_avx512(const float* x, float* y, size_t n) { apply<imutext::gelu_avx512>(x, y, n); }
void erf_avx512(const float* x, float* y, size_t n) { apply<imutext::erf_avx512>(x, y, n); }

}  // namespace imutext::detail
