#pragma once
// Attention family, scalar references. Every attention in the model splits heads
// contiguously: head h owns columns h·dh … (h+1)·dh−1 of q, k and v (SPEC §3.4).
// All of them are one query row against a set of keys with a per-pair logit rule, so
// they share one core (attention.cpp) and differ only in which keys a query sees and
// how its logits are adjusted.
#include <cstdint>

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
inline int shift_region(int p, int L, int window) {
  return p < L - window ? 0 : (p < L - window / 2 ? 1 : 2);
}

// UGSA (SPEC §3.4): per frame, 6 sensor tokens attend to each other with logits
// q·k / (sqrt(dh) · u_k). qkv: [T·6, 3c], u: [T, 6], out: [T·6, c].
void ugsa_attention_ref(const float* qkv, const float* u, int T, int c, int heads, float* out);

// Plain self-attention (text blocks, CLIP blocks). qkv: [L, 3w], out: [L, w].
// causal: query i sees keys j ≤ i. key_valid: [L] (0 = padded, masked as a key) or
// nullptr for all valid.
void self_attention_ref(const float* qkv, int L, int w, int heads, bool causal,
                        const uint8_t* key_valid, float* out);

// Cross-attention (SPEC §6): q: [T, C], kv: [Nk, 2C] (k | v), out: [T, C].
void cross_attention_ref(const float* q, const float* kv, int T, int Nk, int C, int heads,
                         const uint8_t* key_valid, float* out);

}  // namespace imutext
