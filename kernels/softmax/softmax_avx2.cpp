// Softmax, avx2 variant: the template of kernels/softmax/softmax_impl.h on vec::VecAvx2.
#include "kernels/softmax/softmax.h"
#include "kernels/softmax/softmax_impl.h"

namespace imutext {
namespace {
constexpr SoftmaxVariant kVariants[] = {
    {"f32-softmax-2pass-avx2", Isa::kAvx2, &vec::softmax_t<vec::VecAvx2>},
};
}  // namespace
namespace detail {
std::span<const SoftmaxVariant> softmax_variants_avx2() { return kVariants; }
}  // namespace detail
}  // namespace imutext
