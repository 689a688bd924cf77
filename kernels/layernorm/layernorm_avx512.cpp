// LayerNorm, avx512 variant: the template of kernels/layernorm/layernorm_impl.h on vec::VecAvx512.
// clang-format off
#include "kernels/common/avx512_unit.h"  // first: its pragmas cover the whole unit
// clang-format on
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
