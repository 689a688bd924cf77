// imutext run --mode window|stream|offline, as a user runs it.
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "kernels/pose/pose.h"
#include "model/drivers/golden.h"
#include "model/drivers/sequence.h"
#include "model/graph/preprocess.h"
#include "model/io/safetensors.h"
#include "tests/support/test_util.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;
const std::string kCli = IMUTEXT_CLI;

using Result = CliResult;
using cli::have;
using cli::sh;
std::string tmp(const std::string& name) { return cli::tmp("imutext_modes_", name); }

TEST(CliModes, OfflineSequenceMatchesReferenceByDefault) {
  if (!have("sequence.ref.tiny_offline_stress.safetensors")) GTEST_SKIP() << "no sequence golden";
  const std::string out = tmp("offline.safetensors"), ref = kDir + "/sequence.ref.tiny_offline_stress.safetensors";
  for (const char* engine : {"fast", "plain"}) {
    const Result r = sh("run --weights " + kDir + "/tiny_offline_stress.safetensors --input " + ref + " --output " +
                        out + " --reference " + ref + " --engine " + engine);
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("windows   3 (offline)"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("within SPEC tolerance"), std::string::npos) << r.out;
  }
  const SafeTensors o = SafeTensors::open(out);
  for (const char* name : {"rot6d", "rotmat", "pos", "root_vel", "sigma", "rot6d_smoothed", "rotmat_smoothed",
                           "pos_smoothed", "root_vel_smoothed", "sim"})
    EXPECT_TRUE(o.has(name)) << name;
  EXPECT_EQ(o.info("rotmat").shape, (std::vector<int64_t>{167, 15, 3, 3}));
  EXPECT_EQ(o.info("sim").shape, (std::vector<int64_t>{3}));
}

// SPEC §7/§8: the offline outputs are smoothed once, over the stitched sequence. The
// CLI's tensors equal run_sequence's own (plain engine, so bit for bit), and
// head.out_smoothed is smooth(head.out), not smooth(smooth(head.out)).
TEST(CliModes, OfflineOutputIsRunSequenceSmoothedOnce) {
  if (!have("sequence.ref.tiny_offline_stress.safetensors")) GTEST_SKIP() << "no sequence golden";
  const std::string out = tmp("offline_once.safetensors"), ref = kDir + "/sequence.ref.tiny_offline_stress.safetensors";
  const Result r = sh("run --mode offline --engine plain --weights " + kDir +
                      "/tiny_offline_stress.safetensors --input " + ref + " --output " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  const Model model = Model::load(kDir + "/tiny_offline_stress.safetensors");
  const Config& cfg = model.config;
  const SafeTensors in = SafeTensors::open(ref);
  const auto raw = in.to_f32("imu_raw");
  const int64_t L = in.info("imu_raw").shape[0];
  std::vector<float> imu(raw.size());
  normalize_imu(raw.data(), L, cfg.acc_scale, imu.data());
  const SequenceOutputs s =
      run_sequence(model, imu.data(), L, read_sequence_labels(cfg, in),
                   [&](const float* w, const WindowLabels& lb) { return run_window_plain(model, w, &lb); });
  const SafeTensors o = SafeTensors::open(out);
  int compared = 0;
  for (const auto& t : sequence_output_tensors(cfg, s)) {
    ASSERT_TRUE(o.has(t.name)) << t.name;
    EXPECT_EQ(o.info(t.name).shape, t.shape) << t.name;
    EXPECT_EQ(o.to_f32(t.name), t.data) << t.name << " differs from run_sequence's";
    ++compared;
  }
  EXPECT_EQ(compared, 12);  // sigma, head.out, 4 split, head.out_smoothed, 4 split, sim
  const int Y = cfg.head_out();
  const auto y = o.to_f32("head.out"), ys = o.to_f32("head.out_smoothed");
  std::vector<float> once(y.size()), twice(y.size());
  smooth_ref(y.data(), static_cast<int>(L), Y, cfg.smooth_window, once.data());
  smooth_ref(once.data(), static_cast<int>(L), Y, cfg.smooth_window, twice.data());
  EXPECT_EQ(ys, once);
  EXPECT_NE(ys, twice);
  const auto want = in.to_f32("head.out_smoothed");
  const auto d = compare_tensor("head.out_smoothed", {L, Y}, ys.data(), want.data(), static_cast<int64_t>(want.size()));
  EXPECT_TRUE(d.ok) << "rel_err " << d.rel_err;
}

// --engine fast runs token labels through the CLIP tower on the optimised kernels,
// --engine plain through the scalar one; the outputs agree within the SPEC tolerance.
TEST(CliModes, OfflineTokenLabelsUseTheEnginesClipTower) {
  if (!have("sequence.ref.tiny_offline_stress.safetensors")) GTEST_SKIP() << "no sequence golden";
  const std::string ref = kDir + "/sequence.ref.tiny_offline_stress.safetensors";
  std::map<std::string, std::string> out;
  for (const char* engine : {"fast", "plain"}) {
    out[engine] = tmp(std::string("tower_") + engine + ".safetensors");
    const Result r = sh("run --mode offline --engine " + std::string(engine) + " --weights " + kDir +
                        "/tiny_offline_stress.safetensors --input " + ref + " --output " + out[engine]);
    ASSERT_EQ(r.code, 0) << r.out;
    const std::string want = std::string("25 token labels through the CLIP tower (") +
                             (std::string(engine) == "fast" ? "optimised kernels" : "plain engine") + ")";
    EXPECT_NE(r.out.find(want), std::string::npos) << r.out;
  }
  const SafeTensors f = SafeTensors::open(out["fast"]), p = SafeTensors::open(out["plain"]);
  for (const std::string& name : p.names()) {
    const auto a = f.to_f32(name), b = p.to_f32(name);
    ASSERT_EQ(a.size(), b.size()) << name;
    const auto d = compare_tensor(name, p.info(name).shape, a.data(), b.data(), static_cast<int64_t>(b.size()));
    EXPECT_TRUE(d.ok) << name << ": fast vs plain rel_err " << d.rel_err;
  }
}

TEST(CliModes, StreamModeOnSampleAndModeErrors) {
  if (!have("sample_imu.ref.tiny_online_default.safetensors")) GTEST_SKIP() << "no sample reference";
  const std::string w = kDir + "/tiny_online_default.safetensors", in = kDir + "/sample_imu.safetensors";
  Result r = sh("run --mode stream --weights " + w + " --input " + in + " --output " + tmp("s.safetensors") +
                " --reference " + kDir + "/sample_imu.ref.tiny_online_default.safetensors --threads 1");
  EXPECT_EQ(r.code, 0) << r.out;
  r = sh("run --mode window --weights " + w + " --input " + in + " --output " + tmp("x.safetensors"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("needs exactly 80 frames"), std::string::npos) << r.out;
  r = sh("run --mode offline --weights " + w + " --input " + in + " --output " + tmp("x.safetensors"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("offline model"), std::string::npos) << r.out;
  r = sh("run --mode sideways --weights " + w + " --input " + in + " --output " + tmp("x.safetensors"));
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--mode must be"), std::string::npos) << r.out;
}

TEST(CliModes, OfflineLabelsJson) {
  if (!have("sequence.ref.tiny_offline_stress.safetensors")) GTEST_SKIP() << "no sequence golden";
  const std::string js = tmp("labels.json");
  std::ofstream(js) << R"([{"text": "walk", "group": 1, "start_s": 0.0, "end_s": 1.0, "tokens": [254, 7, 255]},
    {"text": "gone", "group": 1, "start_s": 1.0, "end_s": 1.005, "tokens": [254, 8, 255]},
    {"text": "all", "group": 0, "tokens": [254, 9, 9, 255]}])";
  const std::string ref = kDir + "/sequence.ref.tiny_offline_stress.safetensors";
  Result r = sh("run --weights " + kDir + "/tiny_offline_stress.safetensors --input " + ref + " --labels " + js +
                " --output " + tmp("lj.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("empty span"), std::string::npos) << r.out;  // the warning
  // The outputs: the default mode is offline, and the label the warning names was
  // dropped: they equal, tensor for tensor, --mode offline with only the two others.
  const std::string js2 = tmp("labels2.json");
  std::ofstream(js2) << R"([{"text": "walk", "group": 1, "start_s": 0.0, "end_s": 1.0, "tokens": [254, 7, 255]},
    {"text": "all", "group": 0, "tokens": [254, 9, 9, 255]}])";
  r = sh("run --mode offline --weights " + kDir + "/tiny_offline_stress.safetensors --input " + ref + " --labels " +
         js2 + " --output " + tmp("lj2.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  {
    const SafeTensors a = SafeTensors::open(tmp("lj.safetensors")), b = SafeTensors::open(tmp("lj2.safetensors"));
    EXPECT_EQ(a.names(), b.names());
    int compared = 0;
    for (const std::string& name : b.names()) {
      ASSERT_TRUE(a.has(name)) << name;
      EXPECT_EQ(a.info(name).shape, b.info(name).shape) << name;
      const auto x = a.to_f32(name);
      EXPECT_EQ(x, b.to_f32(name)) << name;
      for (float v : x) ASSERT_TRUE(std::isfinite(v)) << name;
      ++compared;
    }
    EXPECT_GE(compared, 10);
    EXPECT_EQ(a.info("rotmat").shape, (std::vector<int64_t>{167, 15, 3, 3}));
    EXPECT_EQ(a.info("sim").shape, (std::vector<int64_t>{3}));  // one per window
  }
  std::ofstream(js) << R"([{"text": "walk", "group": 1, "start": 0, "end": 60}])";
  r = sh("run --weights " + kDir + "/tiny_offline_stress.safetensors --input " + ref + " --labels " + js +
         " --output " + tmp("lj.safetensors"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("tokenizer"), std::string::npos) << r.out;
}

TEST(CliModes, BadReadingNamesFrameAndSensor) {
  if (!have("tiny_online_default.safetensors")) GTEST_SKIP() << "no tiny model";
  const SafeTensors in = SafeTensors::open(kDir + "/sample_imu.safetensors");
  auto raw = in.to_f32("imu_raw");
  raw[100 * 72 + 4 * 12 + 3] = 2.f;
  SafeTensorsWriter w;
  w.add_f32("imu_raw", in.info("imu_raw").shape, raw);
  const std::string bad = tmp("bad.safetensors");
  w.write(bad);
  const Result r = sh("run --weights " + kDir + "/tiny_online_default.safetensors --input " + bad + " --output " +
                      tmp("x.safetensors"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("frame 100, sensor 4"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace imutext
