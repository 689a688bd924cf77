// Activations, wasm variant (the Emscripten build only, -msimd128): the templates of
// kernels/activation/activation_impl.h on vec::VecWasm (GELU and erf are the GEMM epilogue's, kernels/common/vmath.h,
// on xsimd::wasm128).
#include "kernels/activation/activation.h"
#include "kernels/activation/activation_impl.h"

namespace imutext {
namespace {
constexpr ActivationVariant kVariants[] = {
    {"f32-vact-wasm", Isa::kWasm, &vec::gelu_t<vec::VecWasm>, &vec::quick_gelu_t<vec::VecWasm>,
     &vec::softplus_floor_t<vec::VecWasm>, &vec::exp_t<vec::VecWasm>, &vec::erf_t<vec::VecWasm>},
};
}  // namespace
namespace detail {
std::span<const ActivationVariant> activation_variants_wasm() { return kVariants; }
}  // namespace detail
}  // namespace imutext
