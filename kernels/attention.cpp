#include "kernels/attention.h"

#include <cmath>
#include <limits>
#include <vector>

#include "kernels/softmax.h"

namespace imutext {
namespace {

constexpr float kExcluded = -std::numeric_limits<float>::infinity();

// The shared core: one query row of one head against nk keys. key(j) gives the
// pointer to key j's head slice, value(j) likewise, logit(j, dot) turns q·k_j into
// the final logit or kExcluded.
template <class KeyFn, class ValFn, class LogitFn>
void attend_row(const float* q, int nk, int dh, KeyFn key, ValFn value, LogitFn logit,
                std::vector<float>& p, float* out) {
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
          q, I, dh,
          [&](int j) { return a.qkv + static_cast<int64_t>(token(w0 + j)) * ld + a.D + h * dh; },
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

void self_attention_ref(const float* qkv, int L, int w, int heads, bool causal,
                        const uint8_t* key_valid, float* out) {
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

void cross_attention_ref(const float* q, const float* kv, int T, int Nk, int C, int heads,
                         const uint8_t* key_valid, float* out) {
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
