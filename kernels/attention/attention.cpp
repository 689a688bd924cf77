#include "kernels/attention/attention.h"

#include <cmath>
#include <limits>
#include <vector>

#include "kernels/common/registry.h"
#include "kernels/softmax/softmax.h"

namespace imutext {
namespace {

constexpr float kExcluded = -std::numeric_limits<float>::infinity();

// The shared core: one query row of one head against nk keys. key(j) gives the
// pointer to key j's head slice, value(j) likewise, logit(j, dot) turns q·k_j into
// the final logit or kExcluded.
template <class KeyFn, class ValFn, class LogitFn>
void attend_row(const float* q, int nk, int dh, KeyFn key, ValFn value, LogitFn logit, std::vector<float>& p,
                float* out) {
  p.resize(nk);
  for (int j = 0; j < nk; ++j) {
    const float* k = key(j);
    double dot = 0.0;
    for (int d = 0; d < dh; ++d) dot += static_cast<double>(q[d]) * k[d];
    p[j] = logit(j, dot);
  }
  softmax_ref(p.data(), nk);
  for (int d = 0; d < dh; ++d) {
    double acc = 0.0;
    for (int j = 0; j < nk; ++j)
      if (p[j] != 0.f) acc += static_cast<double>(p[j]) * value(j)[d];
    out[d] = static_cast<float>(acc);
  }
}

}  // namespace

void window_attention_ref(const WindowAttnArgs& a) {
  const int dh = a.D / a.heads, ld = 3 * a.D, I = a.window;
  const double scale = 1.0 / std::sqrt(static_cast<double>(dh));
  std::vector<float> p;
  // Shifted position s holds token (s + shift) mod L: roll(x, −shift) by addressing.
  auto token = [&](int s) { return (s + a.shift) % a.L; };
  for (int h = 0; h < a.heads; ++h) {
    for (int s = 0; s < a.L; ++s) {
      const int w0 = s / I * I, i = s - w0;
      const float* q = a.qkv + static_cast<int64_t>(token(s)) * ld + h * dh;
      const int rq = shift_region(s, a.L, I);
      attend_row(
          q, I, dh, [&](int j) { return a.qkv + static_cast<int64_t>(token(w0 + j)) * ld + a.D + h * dh; },
          [&](int j) { return a.qkv + static_cast<int64_t>(token(w0 + j)) * ld + 2 * a.D + h * dh; },
          [&](int j, double dot) {
            if (a.shift > 0 && shift_region(w0 + j, a.L, I) != rq) return kExcluded;
            const float b = a.rel_bias[(i - j + a.bias_window - 1) * a.heads + h];
            return static_cast<float>(dot * scale + b);
          },
          p, a.out + static_cast<int64_t>(token(s)) * a.D + h * dh);
    }
  }
}

void ugsa_attention_ref(const float* qkv, const float* u, int T, int c, int heads, float* out) {
  const int dh = c / heads, ld = 3 * c;
  const double sq = std::sqrt(static_cast<double>(dh));
  std::vector<float> p;
  for (int t = 0; t < T; ++t) {
    const float* f = qkv + static_cast<int64_t>(t) * 6 * ld;
    for (int h = 0; h < heads; ++h)
      for (int jq = 0; jq < 6; ++jq)
        attend_row(
            f + jq * ld + h * dh, 6, dh, [&](int k) { return f + k * ld + c + h * dh; },
            [&](int k) { return f + k * ld + 2 * c + h * dh; },
            [&](int k, double dot) { return static_cast<float>(dot / (sq * u[t * 6 + k])); }, p,
            out + (static_cast<int64_t>(t) * 6 + jq) * c + h * dh);
  }
}

void self_attention_ref(const float* qkv, int L, int w, int heads, bool causal, const uint8_t* key_valid, float* out) {
  const int dh = w / heads, ld = 3 * w;
  const double scale = 1.0 / std::sqrt(static_cast<double>(dh));
  std::vector<float> p;
  for (int h = 0; h < heads; ++h)
    for (int i = 0; i < L; ++i)
      attend_row(
          qkv + static_cast<int64_t>(i) * ld + h * dh, L, dh,
          [&](int j) { return qkv + static_cast<int64_t>(j) * ld + w + h * dh; },
          [&](int j) { return qkv + static_cast<int64_t>(j) * ld + 2 * w + h * dh; },
          [&](int j, double dot) {
            if ((causal && j > i) || (key_valid && !key_valid[j])) return kExcluded;
            return static_cast<float>(dot * scale);
          },
          p, out + static_cast<int64_t>(i) * w + h * dh);
}

void cross_attention_ref(const float* q, const float* kv, int T, int Nk, int C, int heads, const uint8_t* key_valid,
                         float* out) {
  const int dh = C / heads;
  const double scale = 1.0 / std::sqrt(static_cast<double>(dh));
  std::vector<float> p;
  for (int h = 0; h < heads; ++h)
    for (int t = 0; t < T; ++t)
      attend_row(
          q + static_cast<int64_t>(t) * C + h * dh, Nk, dh,
          [&](int j) { return kv + static_cast<int64_t>(j) * 2 * C + h * dh; },
          [&](int j) { return kv + static_cast<int64_t>(j) * 2 * C + C + h * dh; },
          [&](int j, double dot) {
            if (key_valid && !key_valid[j]) return kExcluded;
            return static_cast<float>(dot * scale);
          },
          p, out + static_cast<int64_t>(t) * C + h * dh);
}

}  // namespace imutext

// ---------------------------------------------------------------------------------
// Fast paths: the window table, argument checks, variants table and dispatch.
#include <stdexcept>
#include <string>

#include "kernels/attention/attention_impl.h"

namespace imutext {
namespace {

using AS = vec::Attention<vec::VecScalar>;
constexpr AttentionVariant kScalarVariants[] = {
    {"f32-attention-kt-scalar", Isa::kScalar, &AS::window, &AS::ugsa, &AS::self, &AS::cross},
};

void require(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("imutext attention: ") + what);
}
void check_heads(int width, int heads, int max_dh) {
  require(heads > 0 && width > 0 && width % heads == 0, "heads must divide the width");
  require(width / heads <= max_dh, "head width above the limit (kernels/attention/attention.h)");
}
void check_range(int b, int e, int n) { require(0 <= b && b <= e && e <= n, "bad row/item range"); }

}  // namespace

std::span<const AttentionVariant> attention_variants() {
  return registry::join<AttentionVariant>({IMUTEXT_ISA_TABLES(attention_variants) kScalarVariants});
}

const AttentionVariant& attention_variant(Isa isa) {
  return registry::variant_cached(attention_variants(), isa, "attention");
}

size_t window_attention_table_floats(int L, int heads, int window) {
  return static_cast<size_t>(heads) * static_cast<size_t>(L / window) * window * window;
}

void window_attention_table(const float* rel_bias, int L, int heads, int window, int bias_window, int shift,
                            float* dst) {
  require(window > 0 && L % window == 0 && window <= bias_window, "bad window");
  const int I = window, nw = L / I;
  for (int h = 0; h < heads; ++h)
    for (int w = 0; w < nw; ++w)
      for (int i = 0; i < I; ++i)
        for (int j = 0; j < I; ++j) {
          const int si = w * I + i, sj = w * I + j;
          float v = rel_bias[(i - j + bias_window - 1) * heads + h];
          if (shift > 0 && shift_region(si, L, I) != shift_region(sj, L, I)) v = kExcluded;
          dst[((static_cast<size_t>(h) * nw + w) * I + i) * I + j] = v;
        }
}

void window_attention(const float* qkv, float* out, int L, int D, int heads, int window, int shift, const float* table,
                      int item_begin, int item_end) {
  require(window > 0 && window <= kAttnMaxWindow && L % window == 0, "window must divide L, ≤ 64");
  require(shift >= 0 && shift < L, "bad shift");
  check_heads(D, heads, kAttnMaxHeadDim);
  check_range(item_begin, item_end, heads * (L / window));
  attention_variant(best_isa()).window(qkv, out, L, D, heads, window, shift, table, item_begin, item_end);
}

void ugsa_attention(const float* qkv, const float* u, int T, int c, int heads, float* out, int t_begin, int t_end) {
  check_heads(c, heads, kUgsaMaxHeadDim);
  check_range(t_begin, t_end, T);
  attention_variant(best_isa()).ugsa(qkv, u, T, c, heads, out, t_begin, t_end);
}

void self_attention(const float* qkv, int L, int w, int heads, bool causal, const uint8_t* key_valid, float* out,
                    int q_begin, int q_end) {
  require(L > 0 && L <= kAttnMaxKeys, "L above kAttnMaxKeys");
  check_heads(w, heads, kAttnMaxHeadDim);
  check_range(q_begin, q_end, L);
  attention_variant(best_isa()).self(qkv, L, w, heads, causal, key_valid, out, q_begin, q_end);
}

void cross_attention(const float* q, const float* kv, int T, int Nk, int C, int heads, const uint8_t* key_valid,
                     float* out, int t_begin, int t_end) {
  require(Nk > 0 && Nk <= kAttnMaxKeys, "Nk above kAttnMaxKeys");
  check_heads(C, heads, kAttnMaxHeadDim);
  check_range(t_begin, t_end, T);
  attention_variant(best_isa()).cross(q, kv, T, Nk, C, heads, key_valid, out, t_begin, t_end);
}

}  // namespace imutext
