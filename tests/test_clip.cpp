// The CLIP tower on the optimised kernels against the PyTorch golden's text.clip.out
// and the plain engine's tower; padding skipped, thread counts agree, bad tokens named.
#include <filesystem>

#include <gtest/gtest.h>

#include "model/drivers/golden.h"
#include "model/text/clip.h"
#include "tests/test_util.h"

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

}  // namespace
}  // namespace imutext
