// Activations, avx512 variant: the templates of kernels/activation/activation_impl.h on vec::VecAvx512
// clang-format off
#include "kernels/common/avx512_unit.h"  // first: its pragmas cover the whole unit
// clang-format on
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
