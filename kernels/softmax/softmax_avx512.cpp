// Softmax, avx512 variant: the template of kernels/softmax/softmax_impl.h on vec::VecAvx512.
// clang-format off
#include "kernels/common/avx512_unit.h"  // first: its pragmas cover the whole unit
// clang-format on
#include "kernels/softmax/softmax.h"
#include "kernels/softmax/softmax_impl.h"

namespace imutext {
namespace {
constexpr SoftmaxVariant kVariants[] = {
    {"f32-softmax-2pass-avx512", Isa::kAvx512, &vec::softmax_t<vec::VecAvx512>},
};
}  // namespace
namespace detail {
std::span<const SoftmaxVariant> softmax_variants_avx512() { return kVariants; }
}  // namespace detail
}  // namespace imutext
