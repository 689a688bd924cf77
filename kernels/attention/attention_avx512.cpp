// Attention, avx512 variant: the templates of kernels/attention/attention_impl.h on vec::VecAvx512.
// GCC 12 false positive inside its own _mm512_undefined_ps() (bug 105593), reported here
// where the reductions are inlined.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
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
