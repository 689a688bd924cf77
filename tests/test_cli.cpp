// The imutext command-line program, run as a user would: exit codes, messages, files.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "model/safetensors.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;
const std::string kCli = IMUTEXT_CLI;

struct Result {
  int code;
  std::string out;
};

Result sh(const std::string& args) {
  const std::string cmd = kCli + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  while (size_t n = fread(buf.data(), 1, buf.size(), p)) out.append(buf.data(), n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

std::string tmp(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("imutext_cli_" + name)).string();
}

bool have(const std::string& f) { return std::filesystem::exists(kDir + "/" + f); }

TEST(Cli, ValidatePassesOnGolden) {
  if (!have("tiny_offline_stress.golden.safetensors")) GTEST_SKIP() << "no tiny golden";
  const Result r = sh("validate --weights " + kDir + "/tiny_offline_stress.safetensors --golden " + kDir +
                      "/tiny_offline_stress.golden.safetensors");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("0 above tolerance"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("fusion.blocks.1.out"), std::string::npos) << r.out;
}

TEST(Cli, ValidateFailsOnPerturbedGolden) {
  if (!have("tiny_online_default.golden.safetensors")) GTEST_SKIP() << "no tiny golden";
  // Copy the golden with one element of htt.out moved by 1% of the tensor's range.
  const SafeTensors g = SafeTensors::open(kDir + "/tiny_online_default.golden.safetensors");
  SafeTensorsWriter w;
  for (const auto& [k, v] : g.metadata()) w.set_metadata(k, v);
  for (const std::string& n : g.names()) {
    const auto& info = g.info(n);
    if (info.dtype == DType::I32) {
      w.add_i32(n, info.shape, g.to_i32(n));
      continue;
    }
    std::vector<float> d = g.to_f32(n);
    if (n == "htt.out") {
      float mx = 0;
      for (float v : d) mx = std::max(mx, std::fabs(v));
      d[17] += 0.01f * mx;
    }
    w.add_f32(n, info.shape, d);
  }
  const std::string bad = tmp("perturbed.golden.safetensors");
  w.write(bad);
  const Result r = sh("validate --weights " + kDir + "/tiny_online_default.safetensors --golden " + bad);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("FAIL"), std::string::npos) << r.out;
}

TEST(Cli, RunWindowWritesEveryOutput) {
  if (!have("tiny_offline_default.golden.safetensors")) GTEST_SKIP() << "no tiny golden";
  const std::string out = tmp("window_out.safetensors");
  const Result r = sh("run --weights " + kDir + "/tiny_offline_default.safetensors --input " + kDir +
                      "/tiny_offline_default.golden.safetensors --output " + out + " --reference " + kDir +
                      "/tiny_offline_default.golden.safetensors");
  ASSERT_EQ(r.code, 0) << r.out;
  const SafeTensors o = SafeTensors::open(out);
  for (const char* n : {"sigma", "rot6d", "rotmat", "pos", "root_vel", "sim", "rot6d_smoothed"})
    EXPECT_TRUE(o.has(n)) << n;
  EXPECT_EQ(shape_string(o.info("rotmat").shape), "[80, 15, 3, 3]");
}

TEST(Cli, RunStreamsSampleAgainstReference) {
  if (!have("sample_imu.ref.tiny_online_default.safetensors")) GTEST_SKIP() << "no sample reference";
  const std::string out = tmp("stream_out.safetensors");
  const Result r = sh("run --weights " + kDir + "/tiny_online_default.safetensors --input " + kDir +
                      "/sample_imu.safetensors --output " + out + " --reference " + kDir +
                      "/sample_imu.ref.tiny_online_default.safetensors");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("within SPEC tolerance"), std::string::npos) << r.out;
  const SafeTensors o = SafeTensors::open(out);
  const SafeTensors in = SafeTensors::open(kDir + "/sample_imu.safetensors");
  EXPECT_EQ(o.info("rot6d").shape[0], in.info("imu_raw").shape[0]);
}

TEST(Cli, ErrorsNameTheProblem) {
  Result r = sh("run --weights /nonexistent/w.safetensors --input x --output y");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("/nonexistent/w.safetensors"), std::string::npos) << r.out;
  r = sh("frobnicate");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("unknown command 'frobnicate'"), std::string::npos) << r.out;
  r = sh("bench --weights " + kDir + "/tiny_online_default.safetensors --threads zero");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("--threads"), std::string::npos) << r.out;
  r = sh("run --weights " + kDir + "/tiny_online_default.safetensors");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("missing option --input"), std::string::npos) << r.out;
}

TEST(Cli, BenchPrintsMachineReadableLastLine) {
  if (!have("tiny_online_default.safetensors")) GTEST_SKIP() << "no tiny model";
  const Result r = sh("bench --weights " + kDir + "/tiny_online_default.safetensors --runs 20 --threads 1");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto last = r.out.substr(r.out.rfind("median_ms="));
  EXPECT_NE(last.find("p99_ms="), std::string::npos) << r.out;
  EXPECT_NE(last.find("gflops="), std::string::npos) << r.out;
}

}  // namespace
}  // namespace imutext
