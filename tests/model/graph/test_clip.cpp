// The CLIP tower on the optimised kernels against the PyTorch golden's text.clip.out
// and the plain engine's tower; padding skipped, thread counts agree, bad tokens named.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <span>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "model/drivers/golden.h"
#include "model/graph/clip.h"
#include "tests/support/test_util.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;

void expect_tower_matches_golden(const std::string& stem) {
  if (!std::filesystem::exists(kDir + "/" + stem + ".golden.safetensors")) GTEST_SKIP() << "no " << stem;
  const Model m = Model::load(kDir + "/" + stem + ".safetensors");
  const SafeTensors g = SafeTensors::open(kDir + "/" + stem + ".golden.safetensors");
  const GoldenInputs in = read_golden_inputs(m, g);
  const int n = in.labels.n, w = m.config.text->width;
  const std::vector<float> ref = g.to_f32("text.clip.out");
  std::vector<float> one(static_cast<size_t>(n) * w), two(one.size());
  ClipTower t1(m, 1), t2(m, 2);
  t1.run(in.labels.tokens.data(), n, one.data());
  t2.run(in.labels.tokens.data(), n, two.data());
  const auto d = compare_tensor("text.clip.out", {n, w}, one.data(), ref.data(), static_cast<int64_t>(ref.size()));
  EXPECT_TRUE(d.ok) << stem << ": rel_err " << d.rel_err;
  EXPECT_EQ(one, two) << "1 and 2 threads differ";
  EXPECT_LT(t1.last_rows(), t1.last_full_rows()) << "padding after EOT was not skipped";
  // Against the plain engine's tower, label by label.
  for (int i = 0; i < n; ++i) {
    const auto p = clip_feature_plain(m, in.labels.tokens.data() + static_cast<size_t>(i) * m.config.text->context);
    const auto di = compare_tensor("clip", {w}, one.data() + static_cast<size_t>(i) * w, p.data(), w);
    EXPECT_LT(di.rel_err, 1e-5) << "label " << i;
  }
}

TEST(ClipTower, TinyStressMatchesGolden) { expect_tower_matches_golden("tiny_offline_stress"); }
TEST(ClipTower, BaseMatchesGolden) { expect_tower_matches_golden("base_offline"); }

TEST(ClipTower, RejectsBadTokens) {
  if (!std::filesystem::exists(kDir + "/tiny_offline_stress.safetensors")) GTEST_SKIP() << "no tiny model";
  const Model m = Model::load(kDir + "/tiny_offline_stress.safetensors");
  const TextConfig& tc = *m.config.text;
  ClipTower t(m, 1);
  std::vector<int32_t> tok(2 * tc.context, 0);
  std::vector<float> f(2 * tc.width);
  tok[0] = tc.sot, tok[1] = 5, tok[2] = tc.eot;
  tok[tc.context] = tc.sot, tok[tc.context + 1] = 7;  // label 1: no EOT
  EXPECT_ERROR(t.run(tok.data(), 2, f.data()), "label 1", "no EOT");
  tok[tc.context + 2] = tc.eot;
  tok[tc.context + 1] = tc.vocab;  // outside the vocabulary
  EXPECT_ERROR(t.run(tok.data(), 2, f.data()), "label 1", "outside the vocabulary", "position 1");
  EXPECT_ERROR(t.run(tok.data(), m.config.max_labels + 1, f.data()), "labels");
  tok[tc.context + 1] = 7;
  t.run(tok.data(), 2, f.data());
  EXPECT_EQ(t.last_rows(), 6);  // 3 live positions per label
  EXPECT_EQ(t.last_full_rows(), 2 * tc.context);
}

// The tower against an independent computation: all `context`
// positions through every block in double precision with plain loops (layernorm,
// Linear, causal attention, QuickGELU), then the row of the first EOT. The tower (and
// the plain engine, and the PyTorch reference) compute only the positions up to EOT;
// this checks that the truncation is right, not that two codes truncate alike.
std::vector<double> clip_full_context(const Model& m, const int32_t* tok) {
  const TextConfig& tc = *m.config.text;
  const int P = tc.context, w = tc.width, H = tc.heads, hd = w / H;
  const auto& prm = m.params;
  auto get = [&](const std::string& n) { return prm.get("text.clip." + n); };
  std::vector<double> x(static_cast<size_t>(P) * w);
  const auto emb = get("token_embedding.weight"), pos = get("positional_embedding");
  for (int i = 0; i < P; ++i)
    for (int d = 0; d < w; ++d) x[i * w + d] = double(emb[size_t(tok[i]) * w + d]) + double(pos[i * w + d]);
  auto layernorm = [&](const std::vector<double>& in, const std::string& n) {
    const auto g = get(n + ".weight"), b = get(n + ".bias");
    std::vector<double> out(in.size());
    for (int i = 0; i < P; ++i) {
      double mean = 0, var = 0;
      for (int d = 0; d < w; ++d) mean += in[i * w + d];
      mean /= w;
      for (int d = 0; d < w; ++d) var += (in[i * w + d] - mean) * (in[i * w + d] - mean);
      var /= w;
      for (int d = 0; d < w; ++d) out[i * w + d] = (in[i * w + d] - mean) / std::sqrt(var + 1e-5) * g[d] + b[d];
    }
    return out;
  };
  // y[i, o] = b[o] + sum_k in[i, k] W[o, k]  (nn.Linear layout, W [out, in])
  auto linear = [&](const std::vector<double>& in, int n_in, std::span<const float> W, std::span<const float> b) {
    const int n_out = static_cast<int>(b.size());
    std::vector<double> out(static_cast<size_t>(P) * n_out);
    for (int i = 0; i < P; ++i)
      for (int o = 0; o < n_out; ++o) {
        double acc = b[o];
        for (int k = 0; k < n_in; ++k) acc += in[size_t(i) * n_in + k] * double(W[size_t(o) * n_in + k]);
        out[size_t(i) * n_out + o] = acc;
      }
    return out;
  };
  for (int l = 0; l < tc.clip_layers; ++l) {
    const std::string p = "transformer.resblocks." + std::to_string(l);
    const auto n1 = layernorm(x, p + ".ln_1");
    const auto qkv = linear(n1, w, get(p + ".attn.in_proj_weight"), get(p + ".attn.in_proj_bias"));
    std::vector<double> att(x.size());
    for (int h = 0; h < H; ++h)
      for (int i = 0; i < P; ++i) {
        std::vector<double> s(i + 1);  // causal: keys 0..i
        double mx = -INFINITY;
        for (int j = 0; j <= i; ++j) {
          double dot = 0;
          for (int d = 0; d < hd; ++d) dot += qkv[i * 3 * w + h * hd + d] * qkv[j * 3 * w + w + h * hd + d];
          s[j] = dot / std::sqrt(double(hd));
          mx = std::max(mx, s[j]);
        }
        double sum = 0;
        for (int j = 0; j <= i; ++j) sum += (s[j] = std::exp(s[j] - mx));
        for (int d = 0; d < hd; ++d) {
          double acc = 0;
          for (int j = 0; j <= i; ++j) acc += s[j] / sum * qkv[j * 3 * w + 2 * w + h * hd + d];
          att[i * w + h * hd + d] = acc;
        }
      }
    const auto o = linear(att, w, get(p + ".attn.out_proj.weight"), get(p + ".attn.out_proj.bias"));
    for (size_t k = 0; k < x.size(); ++k) x[k] += o[k];
    const auto n2 = layernorm(x, p + ".ln_2");
    auto hid = linear(n2, w, get(p + ".mlp.c_fc.weight"), get(p + ".mlp.c_fc.bias"));
    for (double& v : hid) v = v / (1 + std::exp(-1.702 * v));  // QuickGELU: v·σ(1.702 v)
    const auto y = linear(hid, 4 * w, get(p + ".mlp.c_proj.weight"), get(p + ".mlp.c_proj.bias"));
    for (size_t k = 0; k < x.size(); ++k) x[k] += y[k];
  }
  int eot = 0;
  while (tok[eot] != tc.eot) ++eot;
  return {x.begin() + size_t(eot) * w, x.begin() + size_t(eot + 1) * w};
}

TEST(ClipTower, TruncationAtEotMatchesFullContextComputation) {
  if (!std::filesystem::exists(kDir + "/tiny_offline_stress.safetensors")) GTEST_SKIP() << "no tiny model";
  const Model m = Model::load(kDir + "/tiny_offline_stress.safetensors");
  const TextConfig& tc = *m.config.text;
  const int P = tc.context, w = tc.width;
  ASSERT_EQ(P, 77);
  std::mt19937 rng(16);
  std::uniform_int_distribution<int> id(0, tc.vocab - 1);
  auto word = [&] {
    int t;
    do t = id(rng);
    while (t == tc.sot || t == tc.eot);
    return t;
  };
  // Labels with EOT at 2 (shortest), 9, 40, 75 and 76 (full length: no padding).
  const std::vector<int> eots{2, 9, 40, 75, 76};
  const int n = static_cast<int>(eots.size());
  std::vector<int32_t> tok(size_t(n) * P, 0);
  for (int l = 0; l < n; ++l) {
    int32_t* t = tok.data() + size_t(l) * P;
    t[0] = tc.sot;
    for (int i = 1; i < eots[l]; ++i) t[i] = word();
    t[eots[l]] = tc.eot;
  }
  std::vector<float> got(size_t(n) * w);
  ClipTower tower(m, 1);
  tower.run(tok.data(), n, got.data());
  for (int l = 0; l < n; ++l) {
    const std::vector<double> want = clip_full_context(m, tok.data() + size_t(l) * P);
    double err = 0, ref = 0;
    for (int d = 0; d < w; ++d) {
      err = std::max(err, std::abs(double(got[size_t(l) * w + d]) - want[d]));
      ref = std::max(ref, std::abs(want[d]));
    }
    EXPECT_GT(ref, 0) << "label " << l;
    EXPECT_LT(err / ref, 1e-4) << "label " << l << " (EOT at " << eots[l] << "): max err " << err << ", max |ref| "
                               << ref;
  }
  // The full-length label computed all 77 positions; the others fewer.
  EXPECT_EQ(tower.last_rows(), 3 + 10 + 41 + 76 + 77);
}

}  // namespace
}  // namespace imutext
