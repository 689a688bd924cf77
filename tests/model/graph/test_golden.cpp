// End to end against the PyTorch reference exports in weights/: every output and
// named intermediate within the SPEC §9 tolerances.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "model/drivers/golden.h"
#include "model/drivers/sequence.h"
#include "model/graph/preprocess.h"
#include "tests/support/test_util.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;

bool exists(const std::string& f) { return std::filesystem::exists(kDir + "/" + f); }

// engine: 0 plain, else the planned graph on that many threads.
void expect_golden(const std::string& stem, int engine = 0) {
  const std::string w = stem + ".safetensors", g = stem + ".golden.safetensors";
  if (!exists(w) || !exists(g)) GTEST_SKIP() << "no " << kDir << "/" << g << " (made by command 1)";
  const Model model = Model::load(kDir + "/" + w);
  const SafeTensors golden = SafeTensors::open(kDir + "/" + g);
  const auto diffs = engine == 0 ? validate_plain(model, golden) : validate_session(model, golden, engine);
  ASSERT_GT(diffs.size(), 20u) << "the golden holds too few tensors to be a real check";
  for (const auto& d : diffs)
    EXPECT_TRUE(d.ok) << d.name << " " << shape_string(d.shape) << ": rel_err " << d.rel_err << " (tol " << d.tolerance
                      << ") " << d.problem;
}

TEST(Golden, TinyOnlineDefault) { expect_golden("tiny_online_default"); }
TEST(Golden, TinyOnlineStress) { expect_golden("tiny_online_stress"); }
TEST(Golden, TinyOfflineDefault) { expect_golden("tiny_offline_default"); }
TEST(Golden, TinyOfflineStress) { expect_golden("tiny_offline_stress"); }
TEST(Golden, BaseOnline) { expect_golden("base_online"); }
TEST(Golden, BaseOnlineStress) { expect_golden("base_online_stress"); }
TEST(Golden, BaseOffline) { expect_golden("base_offline"); }

// The planned graph (optimised kernels): every output and traced intermediate.
class FastGolden : public ::testing::TestWithParam<std::tuple<std::string, int>> {};
TEST_P(FastGolden, EveryTensor) { expect_golden(std::get<0>(GetParam()), std::get<1>(GetParam())); }
INSTANTIATE_TEST_SUITE_P(
    All, FastGolden,
    ::testing::Combine(::testing::Values("tiny_online_default", "tiny_online_stress", "tiny_offline_default",
                                         "tiny_offline_stress", "base_online", "base_online_stress", "base_offline"),
                       ::testing::Values(1, 2)),
    [](const auto& info) { return std::get<0>(info.param) + "_threads" + std::to_string(std::get<1>(info.param)); });

// The offline golden must cover every intermediate SPEC §9 names for a text model.
TEST(Golden, OfflineGoldenCoversSpecNames) {
  if (!exists("tiny_offline_stress.golden.safetensors")) GTEST_SKIP() << "no tiny offline golden";
  const SafeTensors g = SafeTensors::open(kDir + "/tiny_offline_stress.golden.safetensors");
  for (const char* n : {"sensor.u",
                        "sensor.embed.out",
                        "sensor.blocks.0.out",
                        "sensor.out",
                        "htt.stages.0.blocks.1.out",
                        "htt.stages.0.out",
                        "htt.stages.0.merge.out",
                        "htt.out",
                        "htt.cls.out",
                        "text.clip.out",
                        "text.in",
                        "text.blocks.0.out",
                        "text.out",
                        "fusion.in",
                        "fusion.text_in",
                        "fusion.blocks.0.out",
                        "fusion.out",
                        "head.out",
                        "head.out_smoothed",
                        "sigma",
                        "rot6d",
                        "rotmat",
                        "pos",
                        "root_vel",
                        "sim",
                        "rotmat_smoothed"})
    EXPECT_TRUE(g.has(n)) << n;
}

// Bank path: CLIP features given directly (as a bank supplies them) give the same
// outputs as the tower run from tokens.
TEST(Golden, BankFeaturesEqualTower) {
  if (!exists("tiny_offline_stress.golden.safetensors")) GTEST_SKIP() << "no tiny offline golden";
  const Model model = Model::load(kDir + "/tiny_offline_stress.safetensors");
  const SafeTensors golden = SafeTensors::open(kDir + "/tiny_offline_stress.golden.safetensors");
  GoldenInputs in = read_golden_inputs(model, golden);
  const WindowOutputs tower = run_window_plain(model, in.imu.data(), &in.labels);
  WindowLabels bank = in.labels;
  bank.tokens.clear();
  bank.clip = golden.to_f32("text.clip.out");
  const WindowOutputs banked = run_window_plain(model, in.imu.data(), &bank);
  const auto d = compare_tensor("head.out", {}, banked.head_out.data(), tower.head_out.data(),
                                static_cast<int64_t>(tower.head_out.size()));
  EXPECT_LT(d.rel_err, 1e-5);
}

// SPEC §8 streaming over the shipped sample against the reference stream driver.
TEST(Golden, SampleStreamMatchesReference) {
  const std::string ref = "sample_imu.ref.tiny_online_default.safetensors";
  if (!exists(ref) || !exists("sample_imu.safetensors")) GTEST_SKIP() << "no " << ref;
  const Model model = Model::load(kDir + "/tiny_online_default.safetensors");
  const SafeTensors in = SafeTensors::open(kDir + "/sample_imu.safetensors");
  const SafeTensors want = SafeTensors::open(kDir + "/" + ref);
  const auto raw = in.to_f32("imu_raw");
  const int64_t L = in.info("imu_raw").shape[0];
  std::vector<float> imu(raw.size());
  normalize_imu(raw.data(), L, model.config.acc_scale, imu.data());
  const SequenceOutputs s =
      run_stream(model.config, imu.data(), L, [&](const float* w) { return run_window_plain(model, w, nullptr); });
  EXPECT_EQ(s.frames, L);
  Config seq = model.config;
  seq.frames = static_cast<int>(L);
  const WindowOutputs o{.sigma = s.sigma, .head_out = s.head_out, .rotmat = s.rotmat};
  int compared = 0;
  for (const auto& t : window_output_tensors(seq, o)) {
    if (!want.has(t.name)) continue;
    const auto r = want.to_f32(t.name, t.shape);
    const auto d = compare_tensor(t.name, t.shape, t.data.data(), r.data(), static_cast<int64_t>(r.size()));
    EXPECT_TRUE(d.ok) << t.name << ": rel_err " << d.rel_err;
    ++compared;
  }
  EXPECT_EQ(compared, 4);  // sigma rot6d pos root_vel; rotmat from the reference's 6D:
  const auto want_rot = rotmat_of_rot6d(want.to_f32("rot6d"), L, 90, 15);
  EXPECT_TRUE(compare_tensor("rotmat", {}, s.rotmat.data(), want_rot.data(), L * 135).ok);
}

}  // namespace
}  // namespace imutext
