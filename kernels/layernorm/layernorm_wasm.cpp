// LayerNorm, wasm variant (the Emscripten build only, -msimd128): the template of kernels/layernorm/layernorm_impl.h on
// vec::VecWasm.
#include "kernels/layernorm/layernorm.h"
#include "kernels/layernorm/layernorm_impl.h"

namespace imutext {
namespace {
constexpr LayerNormVariant kVariants[] = {
    {"f32-layernorm-2pass-wasm", Isa::kWasm, &vec::layernorm_t<vec::VecWasm>},
};
}  // namespace
namespace detail {
std::span<const LayerNormVariant> layernorm_variants_wasm() { return kVariants; }
}  // namespace detail
}  // namespace imutext
