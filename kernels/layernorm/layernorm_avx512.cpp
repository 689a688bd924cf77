// LayerNorm, avx512 variant: the template of kernels/layernorm/layernorm_impl.h on vec::VecAvx512.
// GCC 12 false positive inside its own _mm512_undefined_ps() (bug 105593), reported here
// where the reductions are inlined.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "kernels/layernorm/layernorm.h"
#include "kernels/layernorm/layernorm_impl.h"

namespace imutext {
namespace {
constexpr LayerNormVariant kVariants[] = {
    {"f32-layernorm-2pass-avx512", Isa::kAvx512, &vec::layernorm_t<vec::VecAvx512>},
};
}  // namespace
namespace detail {
std::span<const LayerNormVariant> layernorm_variants_avx512() { return kVariants; }
}  // namespace detail
}  // namespace imutext
