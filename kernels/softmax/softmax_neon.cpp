// Softmax, neon variant (AArch64 builds only): the template of kernels/softmax/softmax_impl.h on vec::VecNeon.
#include "kernels/softmax/softmax.h"
#include "kernels/softmax/softmax_impl.h"

namespace imutext {
namespace {
constexpr SoftmaxVariant kVariants[] = {
    {"f32-softmax-2pass-neon", Isa::kNeon, &vec::softmax_t<vec::VecNeon>},
};
}  // namespace
namespace detail {
std::span<const SoftmaxVariant> softmax_variants_neon() { return kVariants; }
}  // namespace detail
}  // namespace imutext
