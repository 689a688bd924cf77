// Activations, neon variant (AArch64 builds only): the templates of kernels/activation/activation_impl.h on
// vec::VecNeon (GELU and erf are the GEMM epilogue's, kernels/common/vmath.h, on xsimd::neon64).
#include "kernels/activation/activation.h"
#include "kernels/activation/activation_impl.h"

namespace imutext {
namespace {
constexpr ActivationVariant kVariants[] = {
    {"f32-vact-neon", Isa::kNeon, &vec::gelu_t<vec::VecNeon>, &vec::quick_gelu_t<vec::VecNeon>,
     &vec::softplus_floor_t<vec::VecNeon>, &vec::exp_t<vec::VecNeon>, &vec::erf_t<vec::VecNeon>},
};
}  // namespace
namespace detail {
std::span<const ActivationVariant> activation_variants_neon() { return kVariants; }
}  // namespace detail
}  // namespace imutext
