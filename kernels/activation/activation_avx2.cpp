// Activations, avx2 variant: the templates of kernels/eltwise_impl.h on vec::VecAvx2
// (GELU is the GEMM epilogue's gelu_avx2; exp, quick_gelu, softplus from kernels/vec.h).
#include "kernels/activation/activation.h"
#include "kernels/common/eltwise_impl.h"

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
