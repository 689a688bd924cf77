// Attention family: every variant of attention_variants() (unsupported ISAs skip)
// against the scalar references at the base shapes (SPEC §2), with tails (head widths
// and key counts not multiples of 16, windows > 16, T not a multiple of 16), shifted
// windows (the last window always holds a region boundary), masks fully on and off, and
// work ranges split in two compared with the whole call (must be bit-identical).
//
// Inputs are U(−2, 2) (rel_bias U(−1, 1), u ∈ [0.2, 3]) so that attention is far from
// uniform. Tolerance per output element, ε = 2^-23:
//   |out − ref| ≤ 4ε·vmax·(dh·A + nk + 8),   A = scale·dh·qmax·kmax + bmax
// (dh·ε·A bounds the float dot's error in a logit, which moves each weight relatively by
// at most twice that; nk·ε is the P·V sum; 8 covers exp, the sum and the scale).
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/attention/attention.h"
#include "tests/support/variant_test.h"

namespace imutext {

namespace {

std::vector<float> rnd(size_t n, unsigned seed, float lo = -2.f, float hi = 2.f) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<float> d(lo, hi);
  std::vector<float> v(n);
  for (auto& f : v) f = d(g);
  return v;
}

double tol(int dh, int nk, double scale, double bmax = 0.0, double vmax = 2.0, double qk = 2.0) {
  const double A = scale * dh * qk * qk + bmax;
  return 4.0 * FLT_EPSILON * vmax * (dh * A + nk + 8);
}

void expect_close(const std::vector<float>& y, const std::vector<float>& r, double t, const std::string& what) {
  ASSERT_EQ(y.size(), r.size());
  double worst = 0;
  for (size_t i = 0; i < y.size(); ++i) {
    ASSERT_TRUE(std::isfinite(y[i])) << what << " i=" << i;
    worst = std::max(worst, std::fabs(double(y[i]) - r[i]));
    ASSERT_NEAR(y[i], r[i], t) << what << " i=" << i;
  }
  if (std::getenv("IMUTEXT_TEST_VERBOSE")) std::printf("%s: max err %.3g (tol %.3g)\n", what.c_str(), worst, t);
}

class Attention : public VariantTest<AttentionVariant> {};

struct WinCase {
  int L, D, heads, window, bias_window, shift;
};

TEST_P(Attention, Window) {
  const AttentionVariant& v = GetParam();
  const WinCase cases[] = {
      {80, 96, 3, 20, 20, 0},   {80, 96, 3, 20, 20, 10},  {40, 192, 6, 20, 20, 0},
      {40, 192, 6, 20, 20, 10}, {20, 384, 12, 20, 20, 0},  // base stages (+ fusion = the first)
      {30, 39, 3, 10, 10, 5},   {24, 40, 2, 8, 12, 4},     // dh 13, 20; window < bias_window
      {80, 48, 2, 40, 40, 20},  {128, 64, 2, 64, 64, 32},  // windows > 16, the limit
      {10, 24, 1, 10, 20, 0},   {36, 54, 3, 12, 12, 6},    // L < I stage; dh 18
  };
  unsigned seed = 1;
  for (const WinCase& c : cases) {
    const int dh = c.D / c.heads, items = c.heads * (c.L / c.window);
    const auto qkv = rnd(static_cast<size_t>(c.L) * 3 * c.D, seed++);
    const auto rb = rnd(static_cast<size_t>(2 * c.bias_window - 1) * c.heads, seed++, -1.f, 1.f);
    std::vector<float> ref(static_cast<size_t>(c.L) * c.D);
    WindowAttnArgs a{qkv.data(), ref.data(), c.L, c.D, c.heads, c.window, c.bias_window, c.shift, rb.data()};
    window_attention_ref(a);
    std::vector<float> table(window_attention_table_floats(c.L, c.heads, c.window));
    window_attention_table(rb.data(), c.L, c.heads, c.window, c.bias_window, c.shift, table.data());
    std::vector<float> out(ref.size(), 1e9f), split(ref.size(), 1e9f);
    v.window(qkv.data(), out.data(), c.L, c.D, c.heads, c.window, c.shift, table.data(), 0, items);
    const std::string what = std::string(v.name) + " L=" + std::to_string(c.L) + " D=" + std::to_string(c.D) +
                             " shift=" + std::to_string(c.shift);
    expect_close(out, ref, tol(dh, c.window, 1.0 / std::sqrt(dh), 1.0), what);
    const int mid = items / 2 + 1 > items ? items : items / 2;
    v.window(qkv.data(), split.data(), c.L, c.D, c.heads, c.window, c.shift, table.data(), 0, mid);
    v.window(qkv.data(), split.data(), c.L, c.D, c.heads, c.window, c.shift, table.data(), mid, items);
    ASSERT_EQ(split, out) << what << " split";
  }
}

TEST_P(Attention, Ugsa) {
  const AttentionVariant& v = GetParam();
  struct C {
    int T, c, heads;
  } cases[] = {{80, 16, 2}, {37, 12, 3}, {5, 8, 1}, {17, 40, 2}, {1, 16, 2}};
  unsigned seed = 50;
  for (const C& k : cases) {
    const int dh = k.c / k.heads;
    const auto qkv = rnd(static_cast<size_t>(k.T) * 6 * 3 * k.c, seed++);
    const auto u = rnd(static_cast<size_t>(k.T) * 6, seed++, 0.2f, 3.f);
    std::vector<float> ref(static_cast<size_t>(k.T) * 6 * k.c);
    ugsa_attention_ref(qkv.data(), u.data(), k.T, k.c, k.heads, ref.data());
    std::vector<float> out(ref.size(), 1e9f), split(ref.size(), 1e9f);
    v.ugsa(qkv.data(), u.data(), k.T, k.c, k.heads, out.data(), 0, k.T);
    const std::string what = std::string(v.name) + " T=" + std::to_string(k.T) + " c=" + std::to_string(k.c);
    expect_close(out, ref, tol(dh, 6, 1.0 / (std::sqrt(dh) * 0.2)), what);
    const int mid = k.T / 2 + 3 < k.T ? k.T / 2 + 3 : k.T;
    v.ugsa(qkv.data(), u.data(), k.T, k.c, k.heads, split.data(), 0, mid);
    v.ugsa(qkv.data(), u.data(), k.T, k.c, k.heads, split.data(), mid, k.T);
    ASSERT_EQ(split, out) << what << " split";
  }
}

TEST_P(Attention, Cross) {
  const AttentionVariant& v = GetParam();
  struct C {
    int T, Nk, C, heads, mask;
  } cases[] = {{80, 1, 96, 3, 0}, {80, 9, 96, 3, 1},  {80, 33, 96, 3, 1}, {80, 33, 96, 3, 0},
               {80, 9, 96, 3, 2}, {21, 17, 57, 3, 1}, {7, 128, 40, 2, 1}, {80, 33, 96, 3, 3}};
  // mask: 0 none (nullptr), 1 every third label key masked (the CLS, key 0, stays),
  // 2 all valid (explicit), 3 all masked → zeros.
  unsigned seed = 80;
  for (const C& k : cases) {
    const int dh = k.C / k.heads;
    const auto q = rnd(static_cast<size_t>(k.T) * k.C, seed++);
    const auto kv = rnd(static_cast<size_t>(k.Nk) * 2 * k.C, seed++);
    std::vector<uint8_t> valid(k.Nk, 1);
    if (k.mask == 1)
      for (int j = 1; j < k.Nk; j += 3) valid[j] = 0;
    if (k.mask == 3) std::fill(valid.begin(), valid.end(), 0);
    const uint8_t* kvld = k.mask ? valid.data() : nullptr;
    std::vector<float> ref(static_cast<size_t>(k.T) * k.C);
    cross_attention_ref(q.data(), kv.data(), k.T, k.Nk, k.C, k.heads, kvld, ref.data());
    std::vector<float> out(ref.size(), 1e9f), split(ref.size(), 1e9f);
    v.cross(q.data(), kv.data(), k.T, k.Nk, k.C, k.heads, kvld, out.data(), 0, k.T);
    const std::string what = std::string(v.name) + " Nk=" + std::to_string(k.Nk) + " C=" + std::to_string(k.C) +
                             " mask=" + std::to_string(k.mask);
    expect_close(out, ref, tol(dh, k.Nk, 1.0 / std::sqrt(dh)), what);
    if (k.mask == 3)
      for (float f : out) ASSERT_EQ(f, 0.f);
    v.cross(q.data(), kv.data(), k.T, k.Nk, k.C, k.heads, kvld, split.data(), 0, k.T / 3);
    v.cross(q.data(), kv.data(), k.T, k.Nk, k.C, k.heads, kvld, split.data(), k.T / 3, k.T);
    ASSERT_EQ(split, out) << what << " split";
  }
}

// A masked key (weight exactly 0) contributes nothing, even when its value row is not
// finite: as in the references (0·Inf would be NaN). Row groups of 4 and the tail row.
TEST_P(Attention, MaskedKeyWithInfiniteValueContributesNothing) {
  const AttentionVariant& v = GetParam();
  const int T = 7, Nk = 9, C = 96, heads = 3;
  const auto q = rnd(static_cast<size_t>(T) * C, 501);
  auto kv = rnd(static_cast<size_t>(Nk) * 2 * C, 502);
  std::vector<uint8_t> valid(Nk, 1);
  valid[4] = 0;
  for (int d = 0; d < C; ++d) kv[4 * 2 * C + C + d] = INFINITY;  // key 4's value row
  std::vector<float> ref(static_cast<size_t>(T) * C), out(ref.size(), 1e9f);
  cross_attention_ref(q.data(), kv.data(), T, Nk, C, heads, valid.data(), ref.data());
  v.cross(q.data(), kv.data(), T, Nk, C, heads, valid.data(), out.data(), 0, T);
  for (float f : out) ASSERT_TRUE(std::isfinite(f)) << v.name;
  expect_close(out, ref, tol(C / heads, Nk, 1.0 / std::sqrt(C / heads)), std::string(v.name) + " inf value");
}

TEST_P(Attention, Self) {
  const AttentionVariant& v = GetParam();
  struct C {
    int L, w, heads;
    bool causal;
    int mask;
  } cases[] = {{77, 512, 8, true, 0},                                                  // CLIP
               {9, 512, 8, false, 1}, {33, 512, 8, false, 2}, {33, 512, 8, false, 0},  // text blocks
               {13, 63, 3, true, 1},  {128, 64, 2, true, 0},  {20, 40, 4, false, 3},  {1, 16, 1, true, 0}};
  unsigned seed = 120;
  for (const C& k : cases) {
    const int dh = k.w / k.heads;
    const auto qkv = rnd(static_cast<size_t>(k.L) * 3 * k.w, seed++);
    std::vector<uint8_t> valid(k.L, 1);
    if (k.mask == 1)
      for (int j = 1; j < k.L; j += 2) valid[j] = 0;
    if (k.mask == 3) std::fill(valid.begin(), valid.end(), 0);
    const uint8_t* kvld = k.mask ? valid.data() : nullptr;
    std::vector<float> ref(static_cast<size_t>(k.L) * k.w);
    self_attention_ref(qkv.data(), k.L, k.w, k.heads, k.causal, kvld, ref.data());
    std::vector<float> out(ref.size(), 1e9f), split(ref.size(), 1e9f);
    v.self(qkv.data(), k.L, k.w, k.heads, k.causal, kvld, out.data(), 0, k.L);
    const std::string what = std::string(v.name) + " L=" + std::to_string(k.L) + " w=" + std::to_string(k.w) +
                             " mask=" + std::to_string(k.mask);
    expect_close(out, ref, tol(dh, k.L, 1.0 / std::sqrt(dh)), what);
    v.self(qkv.data(), k.L, k.w, k.heads, k.causal, kvld, split.data(), 0, k.L / 2);
    v.self(qkv.data(), k.L, k.w, k.heads, k.causal, kvld, split.data(), k.L / 2, k.L);
    ASSERT_EQ(split, out) << what << " split";
  }
}

INSTANTIATE_VARIANTS(Attention, attention_variants());

TEST(AttentionDispatch, EntryPointsAndLimits) {
  const auto qkv = rnd(80 * 288, 9);
  const auto rb = rnd(39 * 3, 10, -1.f, 1.f);
  std::vector<float> ref(80 * 96), out(80 * 96), table(window_attention_table_floats(80, 3, 20));
  window_attention_ref({qkv.data(), ref.data(), 80, 96, 3, 20, 20, 10, rb.data()});
  window_attention_table(rb.data(), 80, 3, 20, 20, 10, table.data());
  window_attention(qkv.data(), out.data(), 80, 96, 3, 20, 10, table.data(), 0, 12);
  for (size_t i = 0; i < out.size(); ++i) ASSERT_NEAR(out[i], ref[i], 1e-4);
  std::vector<float> big(130 * 3 * 64), o(130 * 64);
  EXPECT_THROW(self_attention(big.data(), 129, 64, 1, false, nullptr, o.data(), 0, 129), std::invalid_argument);
  EXPECT_THROW(self_attention(big.data(), 10, 258, 2, false, nullptr, o.data(), 0, 10), std::invalid_argument);
  EXPECT_THROW(window_attention(big.data(), o.data(), 130, 64, 1, 65, 0, table.data(), 0, 2), std::invalid_argument);
  EXPECT_THROW(cross_attention(big.data(), big.data(), 4, 129, 64, 1, nullptr, o.data(), 0, 4), std::invalid_argument);
  EXPECT_THROW(self_attention(big.data(), 10, 64, 1, false, nullptr, o.data(), 5, 11), std::invalid_argument);
}

}  // namespace
}  // namespace imutext
