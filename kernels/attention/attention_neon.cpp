// Attention, neon variant (AArch64 builds only): the templates of kernels/attention/attention_impl.h on vec::VecNeon.
#include "kernels/attention/attention_impl.h"

namespace imutext {
namespace {
using A = vec::Attention<vec::VecNeon>;
constexpr AttentionVariant kVariants[] = {
    {"f32-attention-kt-neon", Isa::kNeon, &A::window, &A::ugsa, &A::self, &A::cross},
};
}  // namespace
namespace detail {
std::span<const AttentionVariant> attention_variants_neon() { return kVariants; }
}  // namespace detail
}  // namespace imutext
