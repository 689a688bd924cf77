#pragma once
// Array forms of the vector erf / GELU in activation_avx512.h and activation_avx2.h,
// callable from baseline code (tests, element-wise kernels), dispatched on an Isa.
// kScalar is the double-precision reference (gelu_ref, std::erf). y may equal x.
#include <cstddef>

#include "kernels/common/cpu.h"

namespace imutext {

void gelu_vec(Isa isa, const float* x, float* y, size_t n);
void erf_vec(Isa isa, const float* x, float* y, size_t n);

namespace detail {
void gelu_avx512(const float* x, float* y, size_t n);
void erf_avx512(const float* x, float* y, size_t n);
void gelu_avx2(const float* x, float* y, size_t n);
void erf_avx2(const float* x, float* y, size_t n);
}  // namespace detail

}  // namespace imutext
