// Attention, avx512 variant: the templates of kernels/attention/attention_impl.h on vec::VecAvx512.
// clang-format off
#include "kernels/common/avx512_unit.h"  // first: its pragmas cover the whole unit
// clang-format on
#include "kernels/attention/attention_impl.h"

namespace imutext {
namespace {
using A = vec::Attention<vec::VecAvx512>;
constexpr AttentionVariant kVariants[] = {
    {"f32-attention-kt-avx512", Isa::kAvx512, &A::window, &A::ugsa, &A::self, &A::cross},
};
}  // namespace
namespace detail {
std::span<const AttentionVariant> attention_variants_avx512() { return kVariants; }
}  // namespace detail
}  // namespace imutext
