// Softmax, avx512 variant: the template of kernels/softmax/softmax_impl.h on vec::VecAvx512.
// GCC 12 false positive inside its own _mm512_undefined_ps() (bug 105593), reported here
// where the reductions are inlined.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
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
