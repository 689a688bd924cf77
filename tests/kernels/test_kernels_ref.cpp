// Scalar reference kernels against small cases computed independently: by hand, or
// by a differently organised computation in the test (explicit rolls and full masks).
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/activation/activation.h"
#include "kernels/attention/attention.h"
#include "kernels/gemm/gemm.h"
#include "kernels/layernorm/layernorm.h"
#include "kernels/pose/pose.h"
#include "kernels/softmax/softmax.h"
#include "model/graph/preprocess.h"

namespace imutext {
namespace {

std::vector<float> random_vec(size_t n, unsigned seed, float scale = 1.f) {
  std::mt19937 g(seed);
  std::normal_distribution<float> d(0.f, scale);
  std::vector<float> v(n);
  for (float& x : v) x = d(g);
  return v;
}

TEST(GemmRef, HandCaseAllEpilogues) {
  // x = [[1,2,3],[4,5,6]], W = [[1,0,-1],[2,1,0]], b = [0.5, -1]
  const float x[] = {1, 2, 3, 4, 5, 6}, W[] = {1, 0, -1, 2, 1, 0}, b[] = {0.5f, -1.f};
  float y[4];
  gemm_ref({.M = 2, .N = 2, .K = 3, .x = x, .ldx = 3, .w = W, .bias = b, .y = y, .ldy = 2});
  EXPECT_FLOAT_EQ(y[0], -1.5f);  // 1-3+0.5
  EXPECT_FLOAT_EQ(y[1], 3.f);    // 2+2-1
  EXPECT_FLOAT_EQ(y[2], -1.5f);  // 4-6+0.5
  EXPECT_FLOAT_EQ(y[3], 12.f);   // 8+5-1
  float r[4] = {10, 20, 30, 40};
  gemm_ref({.M = 2,
            .N = 2,
            .K = 3,
            .x = x,
            .ldx = 3,
            .w = W,
            .bias = b,
            .y = r,
            .ldy = 2,
            .epilogue = Epilogue::kBiasResidual});
  EXPECT_FLOAT_EQ(r[0], 8.5f);
  EXPECT_FLOAT_EQ(r[3], 52.f);
  float g[4];
  gemm_ref(
      {.M = 2, .N = 2, .K = 3, .x = x, .ldx = 3, .w = W, .bias = b, .y = g, .ldy = 2, .epilogue = Epilogue::kBiasGelu});
  EXPECT_NEAR(g[0], -1.5 * 0.5 * std::erfc(1.5 / std::sqrt(2.0)), 1e-6);
  EXPECT_NEAR(g[3], 12.f, 1e-6);
}

TEST(GemmRef, StridesAndNoBias) {
  // A column block of a wider buffer: ldx 5 (use cols 0..1), ldy 4 (write cols 0..0).
  const float x[] = {1, 2, 9, 9, 9, 3, 4, 9, 9, 9}, W[] = {1, 1};
  float y[8] = {7, 7, 7, 7, 7, 7, 7, 7};
  gemm_ref({.M = 2, .N = 1, .K = 2, .x = x, .ldx = 5, .w = W, .bias = nullptr, .y = y, .ldy = 4});
  EXPECT_FLOAT_EQ(y[0], 3.f);
  EXPECT_FLOAT_EQ(y[4], 7.f);
  EXPECT_FLOAT_EQ(y[1], 7.f);  // untouched
}

TEST(ActivationRef, KnownValues) {
  EXPECT_NEAR(gelu_ref(1.f), 0.8413447460685429, 1e-7);
  EXPECT_NEAR(gelu_ref(-1.f), -0.15865525393145707, 1e-7);
  EXPECT_EQ(gelu_ref(0.f), 0.f);
  EXPECT_EQ(gelu_ref(-40.f), -0.f);
  EXPECT_EQ(gelu_ref(40.f), 40.f);
  EXPECT_NEAR(softplus_ref(0.f), std::log(2.0), 1e-7);
  EXPECT_EQ(softplus_ref(25.f), 25.f);  // above the threshold: identity
  EXPECT_NEAR(softplus_ref(20.f), 20.000000002061153, 1e-5);
  EXPECT_NEAR(softplus_ref(-30.f), 9.357622968840175e-14, 1e-19);
  EXPECT_NEAR(quick_gelu_ref(1.f), 1.0 / (1.0 + std::exp(-1.702)), 1e-7);
}

TEST(LayerNormRef, HandCase) {
  const float x[] = {1, 2, 3, 4}, g[] = {1, 1, 2, 1}, b[] = {0, 0, 0, 1};
  float y[4];
  layernorm_ref(x, 1, 4, 4, g, b, 1e-5f, y, 4);
  const double inv = 1.0 / std::sqrt(1.25 + 1e-5);
  EXPECT_NEAR(y[0], -1.5 * inv, 1e-6);
  EXPECT_NEAR(y[2], 2 * 0.5 * inv, 1e-6);
  EXPECT_NEAR(y[3], 1.5 * inv + 1, 1e-6);
}

TEST(SoftmaxRef, MaskedAndAllMasked) {
  const float inf = std::numeric_limits<float>::infinity();
  float x[] = {0.f, std::log(2.f), -inf};
  softmax_ref(x, 3);
  EXPECT_NEAR(x[0], 1.0 / 3, 1e-7);
  EXPECT_NEAR(x[1], 2.0 / 3, 1e-7);
  EXPECT_EQ(x[2], 0.f);
  float m[] = {-inf, -inf};
  softmax_ref(m, 2);
  EXPECT_EQ(m[0], 0.f);
  EXPECT_EQ(m[1], 0.f);
  float big[] = {1000.f, 1000.f};  // no overflow: max is subtracted
  softmax_ref(big, 2);
  EXPECT_FLOAT_EQ(big[0], 0.5f);
}

// Brute force for window attention: physically roll, build the full L×L allowed
// matrix from window and region membership, attend, roll back.
std::vector<float> window_attention_brute(const std::vector<float>& qkv, int L, int D, int H, int I, int bias_I,
                                          int shift, const std::vector<float>& rel) {
  const int dh = D / H;
  std::vector<float> rolled(qkv.size());
  for (int t = 0; t < L; ++t)  // torch.roll(x, -shift): token t moves to t - shift
    std::copy_n(&qkv[t * 3 * D], 3 * D, &rolled[((t - shift + L) % L) * 3 * D]);
  auto region = [&](int p) {
    if (shift == 0) return 0;
    if (p < L - I) return 0;
    if (p < L - shift) return 1;
    return 2;
  };
  std::vector<float> out_rolled(static_cast<size_t>(L) * D);
  for (int h = 0; h < H; ++h)
    for (int i = 0; i < L; ++i) {
      std::vector<double> logit(L, -1e300);
      double mx = -1e300;
      for (int j = 0; j < L; ++j) {
        if (i / I != j / I || region(i) != region(j)) continue;
        double dot = 0;
        for (int d = 0; d < dh; ++d) dot += rolled[i * 3 * D + h * dh + d] * rolled[j * 3 * D + D + h * dh + d];
        logit[j] = dot / std::sqrt(dh) + rel[((i % I) - (j % I) + bias_I - 1) * H + h];
        mx = std::max(mx, logit[j]);
      }
      double sum = 0;
      for (int j = 0; j < L; ++j) sum += logit[j] > -1e299 ? std::exp(logit[j] - mx) : 0;
      for (int d = 0; d < dh; ++d) {
        double acc = 0;
        for (int j = 0; j < L; ++j)
          if (logit[j] > -1e299) acc += std::exp(logit[j] - mx) / sum * rolled[j * 3 * D + 2 * D + h * dh + d];
        out_rolled[i * D + h * dh + d] = static_cast<float>(acc);
      }
    }
  std::vector<float> out(out_rolled.size());
  for (int p = 0; p < L; ++p)  // roll back by +shift
    std::copy_n(&out_rolled[p * D], D, &out[((p + shift) % L) * D]);
  return out;
}

TEST(WindowAttentionRef, MatchesBruteForceWithAndWithoutShift) {
  struct Case {
    int L, D, H, I, bias_I, shift;
  };
  for (const Case c : {Case{12, 6, 2, 4, 4, 0}, Case{12, 6, 2, 4, 4, 2}, Case{16, 4, 1, 8, 8, 4},
                       Case{6, 6, 3, 6, 10, 0}}) {  // last: L < I uses window L, bias indexed with I
    const auto qkv = random_vec(static_cast<size_t>(c.L) * 3 * c.D, 11 + c.L + c.shift, 1.5f);
    const auto rel = random_vec(static_cast<size_t>(2 * c.bias_I - 1) * c.H, 5, 1.f);
    std::vector<float> out(static_cast<size_t>(c.L) * c.D);
    window_attention_ref({.qkv = qkv.data(),
                          .out = out.data(),
                          .L = c.L,
                          .D = c.D,
                          .heads = c.H,
                          .window = c.I,
                          .bias_window = c.bias_I,
                          .shift = c.shift,
                          .rel_bias = rel.data()});
    const auto want = window_attention_brute(qkv, c.L, c.D, c.H, c.I, c.bias_I, c.shift, rel);
    for (size_t i = 0; i < out.size(); ++i) ASSERT_NEAR(out[i], want[i], 1e-5) << "L=" << c.L << " i=" << i;
  }
}

TEST(WindowAttentionRef, ShiftMaskExcludesOtherRegions) {
  // L = 8, I = 4, shift 2: the last shifted window holds regions 1 ([4,6)) and 2 ([6,8)).
  // Give region 2's values a huge magnitude: region-1 queries must not see them.
  const int L = 8, D = 2, I = 4;
  std::vector<float> qkv(L * 3 * D, 0.f), rel(2 * I - 1, 0.f), out(L * D);
  for (int t = 0; t < L; ++t) {
    const int s = (t - 2 + L) % L;  // shifted position of token t
    const float v = s >= 6 ? 1000.f : 1.f;
    qkv[t * 6 + 4] = v;
    qkv[t * 6 + 5] = v;
  }
  window_attention_ref({.qkv = qkv.data(),
                        .out = out.data(),
                        .L = L,
                        .D = D,
                        .heads = 1,
                        .window = I,
                        .bias_window = I,
                        .shift = 2,
                        .rel_bias = rel.data()});
  // Tokens at shifted 4, 5 are tokens 6, 7: region 1, equal logits → mean of values = 1.
  EXPECT_FLOAT_EQ(out[6 * D], 1.f);
  EXPECT_FLOAT_EQ(out[7 * D], 1.f);
  // Shifted 6, 7 are tokens 0, 1: region 2 → 1000.
  EXPECT_FLOAT_EQ(out[0], 1000.f);
}

TEST(UgsaRef, UncertaintyDividesLogits) {
  // One frame, c = 1, one head: logit(j,k) = q_j k_k / u_k. q = 1, k = 1, v_k = k.
  const int c = 1;
  std::vector<float> qkv(6 * 3 * c), out(6 * c);
  std::vector<float> u = {1, 1, 1, 1, 1, 0.5f};
  for (int s = 0; s < 6; ++s) {
    qkv[s * 3] = 1.f;
    qkv[s * 3 + 1] = 1.f;
    qkv[s * 3 + 2] = static_cast<float>(s);
  }
  ugsa_attention_ref(qkv.data(), u.data(), 1, c, 1, out.data());
  // logits: 1,1,1,1,1,2 → weights e/(5e+e²) ×5, e²/(5e+e²)
  const double e = std::exp(1.0), e2 = std::exp(2.0), z = 5 * e + e2;
  const double want = (e * (0 + 1 + 2 + 3 + 4) + e2 * 5) / z;
  for (int s = 0; s < 6; ++s) EXPECT_NEAR(out[s], want, 1e-6);
}

TEST(SelfAttentionRef, CausalFirstRowIsFirstValueAndPaddingIgnored) {
  const int L = 4, w = 4, H = 2;
  auto qkv = random_vec(L * 3 * w, 3);
  std::vector<float> out(L * w);
  self_attention_ref(qkv.data(), L, w, H, /*causal=*/true, nullptr, out.data());
  for (int d = 0; d < w; ++d) EXPECT_FLOAT_EQ(out[d], qkv[2 * w + d]);
  // Key padding: a padded key with a huge value changes nothing.
  const uint8_t valid[] = {1, 1, 1, 0};
  std::vector<float> a(L * w), b(L * w);
  self_attention_ref(qkv.data(), L, w, H, false, valid, a.data());
  for (int d = 0; d < w; ++d) qkv[3 * 3 * w + 2 * w + d] = 1e6f;
  self_attention_ref(qkv.data(), L, w, H, false, valid, b.data());
  EXPECT_EQ(a, b);
}

TEST(CrossAttentionRef, HandCaseTwoKeys) {
  // T = 1, C = 2, one head: q = [1, 0], keys [0,0] and [ln 3 · √2, 0]; values [1,0], [0,1].
  const float q[] = {1, 0};
  const float l3 = static_cast<float>(std::log(3.0) * std::sqrt(2.0));
  const float kv[] = {0, 0, 1, 0, l3, 0, 0, 1};
  float out[2];
  cross_attention_ref(q, kv, 1, 2, 2, 1, nullptr, out);
  EXPECT_NEAR(out[0], 0.25, 1e-6);
  EXPECT_NEAR(out[1], 0.75, 1e-6);
  const uint8_t valid[] = {1, 0};
  cross_attention_ref(q, kv, 1, 2, 2, 1, valid, out);
  EXPECT_FLOAT_EQ(out[0], 1.f);
  EXPECT_FLOAT_EQ(out[1], 0.f);
}

TEST(PoseRef, Rot6dGramSchmidt) {
  float R[9];
  const float scaled[] = {2, 0, 0, 1, 3, 0};  // non-unit, non-orthogonal → identity
  rot6d_to_rotmat_ref(scaled, R);
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(R[i], (i % 4 == 0) ? 1.f : 0.f, 1e-7);
  const float rz[] = {0, 1, 0, -1, 0, 0};  // 90° about z: columns (0,1,0), (-1,0,0), (0,0,1)
  rot6d_to_rotmat_ref(rz, R);
  const float want[] = {0, -1, 0, 1, 0, 0, 0, 0, 1};
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(R[i], want[i], 1e-7);
  const float zero[] = {0, 0, 0, 0, 0, 0};  // normalize clamps the norm: no NaN
  rot6d_to_rotmat_ref(zero, R);
  for (float v : R) EXPECT_TRUE(std::isfinite(v));
}

TEST(PoseRef, SmoothingAveragesExistingFrames) {
  const float x[] = {0, 3, 6, 9, 12};  // T = 5, 1 channel, window 3
  float y[5];
  smooth_ref(x, 5, 1, 3, y);
  EXPECT_FLOAT_EQ(y[0], 1.5f);  // (0+3)/2
  EXPECT_FLOAT_EQ(y[2], 6.f);
  EXPECT_FLOAT_EQ(y[4], 10.5f);
}

TEST(Preprocess, NormalizeRootFrame) {
  // Root rotated 90° about z (R0 maps body x to world y); sensor 1 has R = R0 and
  // acceleration a0 + (0, 3, 0) world.
  std::vector<float> raw(72, 0.f), out(72);
  const float R0[] = {0, -1, 0, 1, 0, 0, 0, 0, 1};
  for (int s = 0; s < 6; ++s) std::copy_n(R0, 9, &raw[s * 12 + 3]);
  raw[0] = 30.f;  // a0 = (30, 0, 0)
  raw[12] = 30.f;
  raw[13] = 3.f;
  normalize_imu(raw.data(), 1, 30.f, out.data());
  // a'_root = R0ᵀ (30,0,0) / 30 = (0,-1,0)
  EXPECT_NEAR(out[0], 0.f, 1e-7);
  EXPECT_NEAR(out[1], -1.f, 1e-7);
  // a'_1 = R0ᵀ (0,3,0) / 30 = (0.1, 0, 0)
  EXPECT_NEAR(out[12], 0.1f, 1e-7);
  EXPECT_NEAR(out[13], 0.f, 1e-7);
  // R'_1 = R0ᵀ R0 = I, R'_root = R0
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(out[15 + i], (i % 4 == 0) ? 1.f : 0.f, 1e-7);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(out[3 + i], R0[i]);
}

TEST(Preprocess, Sinusoid) {
  float s[4];
  sinusoid(0.0, 4, s, false);
  EXPECT_EQ(s[0], 0.f);
  EXPECT_EQ(s[1], 1.f);
  sinusoid(1.0, 4, s, false);
  EXPECT_FLOAT_EQ(s[0], static_cast<float>(std::sin(1.0)));
  EXPECT_FLOAT_EQ(s[1], static_cast<float>(std::cos(1.0)));
  EXPECT_FLOAT_EQ(s[2], static_cast<float>(std::sin(0.01)));  // 10000^(2/4) = 100
  EXPECT_FLOAT_EQ(s[3], static_cast<float>(std::cos(0.01)));
}

// The plan's ops pass precomputed divisors; the plain engine and load-time tables do
// not: both must give the same bits, and the divisors must be 10000^(2k/d).
TEST(Preprocess, SinusoidDivisorsGiveTheSameBits) {
  for (int d : {2, 4, 96, 512}) {
    const std::vector<double> div = sinusoid_divisors(d);
    ASSERT_EQ(div.size(), static_cast<size_t>(d / 2));
    EXPECT_EQ(div[0], 1.0);
    if (d >= 4) EXPECT_NEAR(div[d / 4], 100.0, 1e-12);  // 10000^(1/2)
    std::vector<float> a(d, 0.25f), b(d, 0.25f);
    for (double t : {0.0, 1.0, 37.5, -12.25, 1234.5678, 1e5 + 0.1}) {
      sinusoid(t, d, a.data(), true);
      sinusoid(t, d, b.data(), true, div.data());
      for (int i = 0; i < d; ++i) ASSERT_EQ(a[i], b[i]) << "d " << d << " t " << t << " element " << i;
    }
  }
}

}  // namespace
}  // namespace imutext
