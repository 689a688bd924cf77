// The C API (model/imutext.h): statuses and messages, a window against a golden, the
// stream in poll mode against the stream reference.
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "model/api/imutext.h"
#include "model/drivers/golden.h"
#include "model/io/safetensors.h"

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
  const auto ref = g.to_f32("head.out");
  EXPECT_TRUE(compare_tensor("head.out", {80, 138}, head.data(), ref.data(), 80 * 138).ok);
  auto bad = imu;
  bad[5 * 72 + 1 * 12 + 3] = NAN;
  EXPECT_EQ(imutext_session_run(s, bad.data(), nullptr, &out), IMUTEXT_ERROR);
  EXPECT_NE(std::string(imutext_last_error()).find("frame 5, sensor 1"), std::string::npos) << imutext_last_error();
  imutext_session_destroy(s);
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
  const auto ref = SafeTensors::open(kDir + "/sample_imu.ref.tiny_online_default.safetensors").to_f32("rotmat");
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

}  // namespace
}  // namespace imutext
