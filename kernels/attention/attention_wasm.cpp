// Attention, wasm variant (the Emscripten build only, -msimd128): the templates of kernels/attention/attention_impl.h
// on vec::VecWasm.
#include "kernels/attention/attention_impl.h"

namespace imutext {
namespace {
using A = vec::Attention<vec::VecWasm>;
constexpr AttentionVariant kVariants[] = {
    {"f32-attention-kt-wasm", Isa::kWasm, &A::window, &A::ugsa, &A::self, &A::cross},
};
}  // namespace
namespace detail {
std::span<const AttentionVariant> attention_variants_wasm() { return kVariants; }
}  // namespace detail
}  // namespace imutext
