// Softmax, wasm variant (the Emscripten build only, -msimd128): the template of kernels/softmax/softmax_impl.h on
// vec::VecWasm.
#include "kernels/softmax/softmax.h"
#include "kernels/softmax/softmax_impl.h"

namespace imutext {
namespace {
constexpr SoftmaxVariant kVariants[] = {
    {"f32-softmax-2pass-wasm", Isa::kWasm, &vec::softmax_t<vec::VecWasm>},
};
}  // namespace
namespace detail {
std::span<const SoftmaxVariant> softmax_variants_wasm() { return kVariants; }
}  // namespace detail
}  // namespace imutext
