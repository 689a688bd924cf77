// LayerNorm, avx2 variant: the template of kernels/layernorm/layernorm_impl.h on vec::VecAvx2.
#include "kernels/layernorm/layernorm.h"
#include "kernels/layernorm/layernorm_impl.h"

namespace imutext {
namespace {
constexpr LayerNormVariant kVariants[] = {
    {"f32-layernorm-2pass-avx2", Isa::kAvx2, &vec::layernorm_t<vec::VecAvx2>},
};
}  // namespace
namespace detail {
std::span<const LayerNormVariant> layernorm_variants_avx2() { return kVariants; }
}  // namespace detail
}  // namespace imutext
