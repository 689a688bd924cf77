// Attention, avx2 variant: the templates of kernels/attention/attention_impl.h on vec::VecAvx2.
#include "kernels/attention/attention_impl.h"

namespace imutext {
namespace {
using A = vec::Attention<vec::VecAvx2>;
constexpr AttentionVariant kVariants[] = {
    {"f32-attention-kt-avx2", Isa::kAvx2, &A::window, &A::ugsa, &A::self, &A::cross},
};
}  // namespace
namespace detail {
std::span<const AttentionVariant> attention_variants_avx2() { return kVariants; }
}  // namespace detail
}  // namespace imutext
