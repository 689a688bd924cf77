// The C API (model/imutext.h): statuses and messages, a window against a golden, the
// stream in poll mode against the stream reference.
#include <bit>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "model/api/imutext.h"
#include "model/drivers/golden.h"
#include "model/drivers/stream.h"
#include "model/io/safetensors.h"
#include "tests/test_util.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;

TEST(CApi, ErrorsAreStatusesWithMessages) {
  imutext_model* m = nullptr;
  EXPECT_EQ(imutext_model_load("/nonexistent.safetensors", &m), IMUTEXT_ERROR);
  EXPECT_EQ(m, nullptr);
  EXPECT_NE(std::string(imutext_last_error()).find("/nonexistent.safetensors"), std::string::npos);
  EXPECT_EQ(imutext_model_load(nullptr, &m), IMUTEXT_ERROR_ARGUMENT);
  EXPECT_EQ(imutext_stream_push(nullptr, nullptr), IMUTEXT_ERROR_ARGUMENT);
  EXPECT_EQ(imutext_model_free(nullptr), IMUTEXT_OK);
  int64_t shape[8];
  int nd = 0;
  EXPECT_EQ(imutext_read_f32((kDir + "/sample_imu.safetensors").c_str(), "nope", nullptr, 0, shape, &nd),
            IMUTEXT_ERROR);
  float small[4];
  EXPECT_EQ(imutext_read_f32((kDir + "/sample_imu.safetensors").c_str(), "imu_raw", small, 4, shape, &nd),
            IMUTEXT_ERROR_BUFFER);
  EXPECT_EQ(nd, 3);
}

TEST(CApi, WindowMatchesGolden) {
  if (!std::filesystem::exists(kDir + "/tiny_online_stress.golden.safetensors")) GTEST_SKIP();
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_stress.safetensors").c_str(), &m), IMUTEXT_OK)
      << imutext_last_error();
  imutext_session* s = nullptr;
  ASSERT_EQ(imutext_session_create(m, 2, &s), IMUTEXT_OK);
  imutext_model_free(m);
  const SafeTensors g = SafeTensors::open(kDir + "/tiny_online_stress.golden.safetensors");
  const auto imu = g.to_f32("imu");
  std::vector<float> head(80 * 138), rot(80 * 135);
  imutext_window_out out{nullptr, head.data(), rot.data(), 0};
  ASSERT_EQ(imutext_session_run(s, imu.data(), nullptr, &out), IMUTEXT_OK) << imutext_last_error();
  // Every output the C API hands back, against the golden.
  const auto ref = g.to_f32("head.out");
  EXPECT_TRUE(compare_tensor("head.out", {80, 138}, head.data(), ref.data(), 80 * 138).ok);
  const auto ref_rot = g.to_f32("rotmat");
  EXPECT_TRUE(compare_tensor("rotmat", {80, 15, 3, 3}, rot.data(), ref_rot.data(), 80 * 135).ok);
  std::vector<float> sigma(80 * 72);
  imutext_window_out only_sigma{sigma.data(), nullptr, nullptr, 0};
  ASSERT_EQ(imutext_session_run(s, imu.data(), nullptr, &only_sigma), IMUTEXT_OK) << imutext_last_error();
  const auto ref_sigma = g.to_f32("sigma");
  EXPECT_TRUE(compare_tensor("sigma", {80, 72}, sigma.data(), ref_sigma.data(), 80 * 72).ok);
  // imutext_normalize: the golden's raw window to its normalised one.
  const auto raw = g.to_f32("imu_raw");
  imutext_model* m2 = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_stress.safetensors").c_str(), &m2), IMUTEXT_OK);
  std::vector<float> norm(raw.size(), -1.f);
  ASSERT_EQ(imutext_normalize(m2, raw.data(), 80, norm.data()), IMUTEXT_OK) << imutext_last_error();
  const auto dn = compare_tensor("imu", {80, 6, 12}, norm.data(), imu.data(), static_cast<int64_t>(imu.size()));
  EXPECT_TRUE(dn.ok) << "imutext_normalize vs the golden's imu: rel_err " << dn.rel_err;
  EXPECT_EQ(imutext_normalize(m2, nullptr, 80, norm.data()), IMUTEXT_ERROR_ARGUMENT);
  imutext_model_free(m2);
  auto bad = imu;
  bad[5 * 72 + 1 * 12 + 3] = NAN;
  EXPECT_EQ(imutext_session_run(s, bad.data(), nullptr, &out), IMUTEXT_ERROR);
  EXPECT_NE(std::string(imutext_last_error()).find("frame 5, sensor 1"), std::string::npos) << imutext_last_error();
  imutext_session_destroy(s);
}

// An offline model through the C API with token labels: every output (sigma,
// head_out, rotmat, sim) against the golden.
TEST(CApi, OfflineWindowWithLabelsMatchesGolden) {
  if (!std::filesystem::exists(kDir + "/tiny_offline_stress.golden.safetensors")) GTEST_SKIP();
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_offline_stress.safetensors").c_str(), &m), IMUTEXT_OK)
      << imutext_last_error();
  imutext_model_info info{};
  ASSERT_EQ(imutext_model_info_get(m, &info), IMUTEXT_OK);
  EXPECT_EQ(info.offline, 1);
  imutext_session* s = nullptr;
  ASSERT_EQ(imutext_session_create(m, 2, &s), IMUTEXT_OK) << imutext_last_error();
  const SafeTensors g = SafeTensors::open(kDir + "/tiny_offline_stress.golden.safetensors");
  const auto imu = g.to_f32("imu");
  const auto tokens = g.to_i32("label_tokens");
  const auto group = g.to_i32("label_group");
  const auto time = g.to_f32("label_time");
  const int n = static_cast<int>(group.size());
  ASSERT_EQ(tokens.size(), static_cast<size_t>(n) * info.label_context);
  imutext_labels labels{n, nullptr, tokens.data(), group.data(), time.data()};
  std::vector<float> sigma(80 * 72), head(80 * 138), rot(80 * 135);
  imutext_window_out out{sigma.data(), head.data(), rot.data(), NAN};
  ASSERT_EQ(imutext_session_run(s, imu.data(), &labels, &out), IMUTEXT_OK) << imutext_last_error();
  for (const auto& [name, buf, shape] : {std::tuple{"sigma", &sigma, std::vector<int64_t>{80, 72}},
                                         std::tuple{"head.out", &head, std::vector<int64_t>{80, 138}},
                                         std::tuple{"rotmat", &rot, std::vector<int64_t>{80, 15, 3, 3}}}) {
    const auto ref = g.to_f32(name);
    ASSERT_EQ(ref.size(), buf->size()) << name;
    const auto d = compare_tensor(name, shape, buf->data(), ref.data(), static_cast<int64_t>(ref.size()));
    EXPECT_TRUE(d.ok) << name << ": rel_err " << d.rel_err;
  }
  const auto sim = g.to_f32("sim");
  ASSERT_EQ(sim.size(), 1u);
  const auto ds = compare_tensor("sim", {}, &out.sim, sim.data(), 1);
  EXPECT_TRUE(ds.ok) << "sim " << out.sim << " vs " << sim[0];
  imutext_session_destroy(s);
  imutext_model_free(m);
}

TEST(CApi, StreamPollMatchesReference) {
  if (!std::filesystem::exists(kDir + "/sample_imu.ref.tiny_online_default.safetensors")) GTEST_SKIP();
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_default.safetensors").c_str(), &m), IMUTEXT_OK);
  imutext_stream_options opt{1, 0, nullptr, nullptr};
  imutext_stream* st = nullptr;
  ASSERT_EQ(imutext_stream_create(m, &opt, &st), IMUTEXT_OK) << imutext_last_error();
  const SafeTensors in = SafeTensors::open(kDir + "/sample_imu.safetensors");
  const auto raw = in.to_f32("imu_raw");
  const int64_t L = in.info("imu_raw").shape[0];
  std::vector<float> rot(L * 135);
  int64_t next = 0;
  imutext_pose p;
  int got = 0;
  const auto drain = [&] {
    while (imutext_stream_poll(st, &p, &got) == IMUTEXT_OK && got) {
      ASSERT_EQ(p.frame, next);
      std::copy_n(p.rotmat, 135, rot.data() + next * 135);
      ++next;
    }
  };
  for (int64_t f = 0; f < L; ++f) {
    ASSERT_EQ(imutext_stream_push(st, raw.data() + f * 72), IMUTEXT_OK) << imutext_last_error();
    drain();
  }
  ASSERT_EQ(imutext_stream_finish(st), IMUTEXT_OK) << imutext_last_error();
  drain();
  EXPECT_EQ(next, L);
  const auto ref = rotmat_of_rot6d(
      SafeTensors::open(kDir + "/sample_imu.ref.tiny_online_default.safetensors").to_f32("rot6d"), L, 90, 15);
  EXPECT_TRUE(compare_tensor("rotmat", {}, rot.data(), ref.data(), L * 135).ok);
  EXPECT_EQ(imutext_stream_finish(st), IMUTEXT_ERROR);
  imutext_stream_destroy(st);
  // Queue full is its own status.
  opt.queue_capacity = 5;
  ASSERT_EQ(imutext_stream_create(m, &opt, &st), IMUTEXT_OK);
  imutext_status s = IMUTEXT_OK;
  for (int64_t f = 0; f < L && s == IMUTEXT_OK; ++f) s = imutext_stream_push(st, raw.data() + f * 72);
  EXPECT_EQ(s, IMUTEXT_ERROR_QUEUE_FULL) << imutext_last_error();
  imutext_stream_destroy(st);
  imutext_model_free(m);
}

// tools/stream_example.c (the C API in callback mode, as a device loop runs it)
// writes every pose; they equal the C++ Stream's on the same input, bit for bit
// (both one thread), frame for frame.
TEST(CApi, StreamExampleMatchesCppStream) {
  const std::string w = kDir + "/tiny_online_default.safetensors", in = kDir + "/sample_imu.safetensors";
  if (!std::filesystem::exists(w)) GTEST_SKIP();
  const std::string poses = (std::filesystem::temp_directory_path() / "imutext_c_stream_poses.f32").string();
  std::filesystem::remove(poses);
  const CliResult r = run_cli(IMUTEXT_STREAM_EXAMPLE, w + " " + in + " 50 " + poses);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("frames in 317, out 317, in order"), std::string::npos) << r.out;
  std::ifstream g(poses, std::ios::binary | std::ios::ate);
  const auto bytes = static_cast<size_t>(g.tellg());
  g.seekg(0);
  std::vector<float> got(bytes / sizeof(float));
  g.read(reinterpret_cast<char*>(got.data()), static_cast<std::streamsize>(bytes));
  constexpr size_t kPose = 138 + 135 + 72;
  const SafeTensors src = SafeTensors::open(in);
  const auto raw = src.to_f32("imu_raw");
  const int64_t L = src.info("imu_raw").shape[0];
  ASSERT_EQ(got.size(), static_cast<size_t>(L) * kPose);

  const auto model = std::make_shared<const Model>(Model::load(w));
  std::vector<float> want;
  int64_t next = 0;
  StreamOptions opt;
  opt.threads = 1;
  opt.on_pose = [&](const StreamPose& p) {
    EXPECT_EQ(p.frame, next++);
    want.insert(want.end(), p.head_out, p.head_out + 138);
    want.insert(want.end(), p.rotmat, p.rotmat + 135);
    want.insert(want.end(), p.sigma, p.sigma + 72);
  };
  Stream st(CompiledModel::compile(model), opt);
  for (int64_t i = 0; i < L; ++i) st.push(raw.data() + i * 72);
  st.finish();
  ASSERT_EQ(want.size(), got.size());
  size_t differ = 0, first = got.size();
  for (size_t i = 0; i < got.size(); ++i)
    if (std::bit_cast<uint32_t>(got[i]) != std::bit_cast<uint32_t>(want[i]) && differ++ == 0) first = i;
  EXPECT_EQ(differ, 0u) << "first at frame " << first / kPose << ", float " << first % kPose << ": C " << got[first]
                        << ", C++ " << want[first];
}

}  // namespace
}  // namespace imutext
