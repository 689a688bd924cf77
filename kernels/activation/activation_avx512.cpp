// Activations, avx512 variant: the templates of kernels/activation/activation_impl.h on vec::VecAvx512
// GCC 12 false positive inside its own _mm512_undefined_ps() (bug 105593), reported here
// where the reductions are inlined.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "kernels/activation/activation.h"
#include "kernels/activation/activation_impl.h"

namespace imutext {
namespace {
constexpr ActivationVariant kVariants[] = {
    {"f32-vact-avx512", Isa::kAvx512, &vec::gelu_t<vec::VecAvx512>, &vec::quick_gelu_t<vec::VecAvx512>,
     &vec::softplus_floor_t<vec::VecAvx512>, &vec::exp_t<vec::VecAvx512>, &vec::erf_t<vec::VecAvx512>},
};
}  // namespace
namespace detail {
std::span<const ActivationVariant> activation_variants_avx512() { return kVariants; }
}  // namespace detail
}  // namespace imutext
