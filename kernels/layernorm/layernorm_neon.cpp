// LayerNorm, neon variant (AArch64 builds only): the template of kernels/layernorm/layernorm_impl.h on vec::VecNeon.
#include "kernels/layernorm/layernorm.h"
#include "kernels/layernorm/layernorm_impl.h"

namespace imutext {
namespace {
constexpr LayerNormVariant kVariants[] = {
    {"f32-layernorm-2pass-neon", Isa::kNeon, &vec::layernorm_t<vec::VecNeon>},
};
}  // namespace
namespace detail {
std::span<const LayerNormVariant> layernorm_variants_neon() { return kVariants; }
}  // namespace detail
}  // namespace imutext
