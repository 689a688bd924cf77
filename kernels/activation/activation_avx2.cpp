// Activations, avx2 variant: the templates of kernels/activation/activation_impl.h on vec::VecAvx2
// (GELU and erf are the GEMM epilogue's, kernels/common/vmath.h).
#include "kernels/activation/activation.h"
#include "kernels/activation/activation_impl.h"

namespace imutext {
namespace {
constexpr ActivationVariant kVariants[] = {
    {"f32-vact-avx2", Isa::kAvx2, &vec::gelu_t<vec::VecAvx2>, &vec::quick_gelu_t<vec::VecAvx2>,
     &vec::softplus_floor_t<vec::VecAvx2>, &vec::exp_t<vec::VecAvx2>, &vec::erf_t<vec::VecAvx2>},
};
}  // namespace
namespace detail {
std::span<const ActivationVariant> activation_variants_avx2() { return kVariants; }
}  // namespace detail
}  // namespace imutext
