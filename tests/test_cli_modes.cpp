// imutext run --mode window|stream|offline, as a user runs it.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "model/io/safetensors.h"
#include "tests/test_util.h"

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
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("empty span"), std::string::npos) << r.out;  // the warning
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
