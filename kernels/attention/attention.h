#pragma once
// Attention family, scalar references. Every attention in the model splits heads
// contiguously: head h owns columns h·dh … (h+1)·dh−1 of q, k and v (SPEC §3.4).
// All of them are one query row against a set of keys with a per-pair logit rule, so
// they share one core (attention.cpp) and differ only in which keys a query sees and
// how its logits are adjusted.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "kernels/common/cpu.h"

namespace imutext {

// Swin window attention (SPEC §4) on the output of a qkv Linear.
// qkv: [L, 3D] (q | k | v), out: [L, D]. `window` is the window actually used (I, or
// L when L ≤ I); `bias_window` is the configured I that indexes rel_bias
// [2·bias_window−1, heads] at i−j+bias_window−1. shift > 0 gives shifted windows: the
// roll by −shift and back is done by index arithmetic, and pairs in different
// regions of the shifted sequence are excluded.
struct WindowAttnArgs {
  const float* qkv = nullptr;
  float* out = nullptr;
  int L = 0, D = 0, heads = 0;
  int window = 0, bias_window = 0, shift = 0;
  const float* rel_bias = nullptr;
};
void window_attention_ref(const WindowAttnArgs& a);

// Region of shifted position p (SPEC §4): [0, L−I) → 0, [L−I, L−I/2) → 1, else 2.
inline int shift_region(int p, int L, int window) { return p < L - window ? 0 : (p < L - window / 2 ? 1 : 2); }

// UGSA (SPEC §3.4): per frame, 6 sensor tokens attend to each other with logits
// q·k / (sqrt(dh) · u_k). qkv: [T·6, 3c], u: [T, 6], out: [T·6, c].
void ugsa_attention_ref(const float* qkv, const float* u, int T, int c, int heads, float* out);

// Plain self-attention (text blocks, CLIP blocks). qkv: [L, 3w], out: [L, w].
// causal: query i sees keys j ≤ i. key_valid: [L] (0 = padded, masked as a key) or
// nullptr for all valid.
void self_attention_ref(const float* qkv, int L, int w, int heads, bool causal, const uint8_t* key_valid, float* out);

// Cross-attention (SPEC §6): q: [T, C], kv: [Nk, 2C] (k | v), out: [T, C].
void cross_attention_ref(const float* q, const float* kv, int T, int Nk, int C, int heads, const uint8_t* key_valid,
                         float* out);

// ---------------------------------------------------------------------------------
// Fast paths (attention_impl.h, one variant per ISA). Same results as the references
// above within float rounding; no allocation: keys, logits and the transposed keys live
// in fixed stack buffers, so sizes are bounded. The entry points below check these
// bounds, throwing std::invalid_argument before touching memory, then run
// attention_variant(best_isa()); a variant's functions assume them checked:
//   window ≤ kAttnMaxWindow, keys (L for self, Nk for cross) ≤ kAttnMaxKeys,
//   head width ≤ kAttnMaxHeadDim (kUgsaMaxHeadDim for UGSA), heads dividing the width.
// Stack use per call: ≤ 66 KB (self/cross), 34 KB (window), 56 KB (UGSA, AVX-512).
// A key whose softmax weight is exactly 0 (excluded) is skipped in P·V, as in the refs.
inline constexpr int kAttnMaxWindow = 64;
inline constexpr int kAttnMaxKeys = 128;
inline constexpr int kAttnMaxHeadDim = 128;
inline constexpr int kUgsaMaxHeadDim = 64;

// Window attention: bias and shift mask combined ONCE at load into a table (additive;
// −inf where excluded), per head and per window of the L/I windows: table[h][w][i][j],
// i, j < I (I = `window`, the window actually used). rel_bias is [2·bias_window−1, heads]
// as in WindowAttnArgs; shift > 0 adds the SPEC §4 region mask.
size_t window_attention_table_floats(int L, int heads, int window);
void window_attention_table(const float* rel_bias, int L, int heads, int window, int bias_window, int shift,
                            float* dst);
// Work items are (window, head) pairs numbered w·heads + h, window-major: a thread's
// share of items is then a contiguous run of windows, i.e. of rows, the rows a
// row-split qkv GEMM (plan::gemm_row_split) left in that thread's cache (2 threads:
// stage 0's unshifted attention 15 → 8 µs per op, bench/RESULTS.md). A thread runs
// [item_begin, item_end). Items write disjoint parts of out. qkv [L, 3D], out [L, D].
void window_attention(const float* qkv, float* out, int L, int D, int heads, int window, int shift, const float* table,
                      int item_begin, int item_end);
// UGSA: frames [t_begin, t_end), frames on the SIMD axis (rows of [T·6, 3c] transposed
// into lanes: in registers on AVX-512, by gathers elsewhere).
void ugsa_attention(const float* qkv, const float* u, int T, int c, int heads, float* out, int t_begin, int t_end);
// Self-attention (text and CLIP blocks): query rows [q_begin, q_end), all heads.
void self_attention(const float* qkv, int L, int w, int heads, bool causal, const uint8_t* key_valid, float* out,
                    int q_begin, int q_end);
// Cross-attention: query rows [t_begin, t_end), all heads.
void cross_attention(const float* q, const float* kv, int T, int Nk, int C, int heads, const uint8_t* key_valid,
                     float* out, int t_begin, int t_end);

// Variants: one per ISA ("f32-attention-kt-avx512": keys transposed, logits as a vector
// over keys). The functions take already-validated arguments (the entry points above
// validate, then call attention_variant(best_isa())); a caller that resolves a variant
// itself checks the bounds above once, when it plans.
struct AttentionVariant {
  std::string_view name;
  Isa isa;
  void (*window)(const float* qkv, float* out, int L, int D, int heads, int window, int shift, const float* table,
                 int item_begin, int item_end);
  void (*ugsa)(const float* qkv, const float* u, int T, int c, int heads, float* out, int t_begin, int t_end);
  void (*self)(const float* qkv, int L, int w, int heads, bool causal, const uint8_t* key_valid, float* out,
               int q_begin, int q_end);
  void (*cross)(const float* q, const float* kv, int T, int Nk, int C, int heads, const uint8_t* key_valid, float* out,
                int t_begin, int t_end);
  bool supported() const { return isa_supported(isa); }
};
std::span<const AttentionVariant> attention_variants();
// The variant of `isa` a compiled model runs (kernels/common/registry.h).
const AttentionVariant& attention_variant(Isa isa);

namespace detail {
std::span<const AttentionVariant> attention_variants_avx512();  // attention_avx512.cpp
std::span<const AttentionVariant> attention_variants_avx2();    // attention_avx2.cpp
std::span<const AttentionVariant> attention_variants_neon();    // attention_neon.cpp (AArch64)
std::span<const AttentionVariant> attention_variants_wasm();    // attention_wasm.cpp (Emscripten)
}  // namespace detail

}  // namespace imutext
