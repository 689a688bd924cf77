// Calibration on synthetic data with known answers: a random world alignment, random
// device-to-bone offsets and acceleration offsets; the calibration must recover them
// and the per-frame conversion must give back the true body-frame (a, R).
#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "imutext/error.h"
#include "model/drivers/calibration.h"
#include "model/graph/preprocess.h"

namespace imutext {
namespace {

using R3 = std::array<double, 9>;
R3 mul(const R3& a, const R3& b) {
  R3 r{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) r[i * 3 + j] += a[i * 3 + k] * b[k * 3 + j];
  return r;
}
R3 tr(const R3& a) {
  R3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r[i * 3 + j] = a[j * 3 + i];
  return r;
}
std::array<double, 3> mv(const R3& a, const std::array<double, 3>& v) {
  return {a[0] * v[0] + a[1] * v[1] + a[2] * v[2], a[3] * v[0] + a[4] * v[1] + a[5] * v[2],
          a[6] * v[0] + a[7] * v[1] + a[8] * v[2]};
}
// Rotation from an axis-angle vector (Rodrigues).
R3 rot(double x, double y, double z) {
  const double t = std::sqrt(x * x + y * y + z * z);
  if (t < 1e-12) return {1, 0, 0, 0, 1, 0, 0, 0, 1};
  x /= t, y /= t, z /= t;
  const double c = std::cos(t), s = std::sin(t), C = 1 - c;
  return {c + x * x * C,     x * y * C - z * s, x * z * C + y * s, y * x * C + z * s, c + y * y * C,
          y * z * C - x * s, z * x * C - y * s, z * y * C + x * s, c + z * z * C};
}

struct Truth {
  R3 R_wi;
  std::array<R3, 6> R_sb;
  std::array<std::array<double, 3>, 6> b;
};

// A raw reading of device s for bone orientation R_wb and true world acceleration a_w.
void reading(const Truth& t, int s, const R3& R_wb, std::array<double, 3> a_w, const CalibrationOptions& o, float* x) {
  const R3 R_is = mul(mul(tr(t.R_wi), R_wb), tr(t.R_sb[s]));  // R_WB = R_WI R_IS R_SB
  for (int i = 0; i < 3; ++i) a_w[i] += t.b[s][i];
  std::array<double, 3> a = mv(tr(t.R_wi), a_w);           // in I
  if (o.frame == AccelFrame::Device) a = mv(tr(R_is), a);  // in S
  const double k = o.unit == AccelUnit::G ? kStandardGravity : 1.0;
  for (int i = 0; i < 3; ++i) x[i] = static_cast<float>(a[i] / k);
  for (int i = 0; i < 9; ++i) x[3 + i] = static_cast<float>(R_is[i]);
}

class CalibrationKnown : public ::testing::TestWithParam<std::tuple<AccelUnit, AccelFrame>> {};

TEST_P(CalibrationKnown, RecoversAlignmentOffsetsAndBodyFrames) {
  const CalibrationOptions opt{std::get<0>(GetParam()), std::get<1>(GetParam())};
  std::mt19937 rng(5);
  std::normal_distribution<double> n01(0, 1);
  const auto rrot = [&](double scale) { return rot(scale * n01(rng), scale * n01(rng), scale * n01(rng)); };
  Truth t;
  t.R_wi = rrot(1.5);
  for (int s = 0; s < 6; ++s) {
    t.R_sb[s] = rrot(1.0);
    t.b[s] = {0.1 * n01(rng), 0.1 * n01(rng), 0.1 * n01(rng)};
  }
  Calibration cal(opt);
  // 1. Device 0 held at a known orientation.
  const R3 known = rrot(1.0);
  const R3 R_is0 = mul(tr(t.R_wi), known);
  float a[9], b[9];
  for (int i = 0; i < 9; ++i) a[i] = static_cast<float>(R_is0[i]), b[i] = static_cast<float>(known[i]);
  EXPECT_THROW(cal.calibrate_tpose(nullptr, 0), Error);
  cal.align_world(a, b);
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(cal.world_alignment()[i], t.R_wi[i], 1e-6);
  // 2–3. Twenty still T-pose frames with small tremor (bones at identity, a_W = 0).
  std::vector<float> tpose(20 * 72);
  for (int f = 0; f < 20; ++f)
    for (int s = 0; s < 6; ++s)
      reading(t, s, rot(1e-4 * n01(rng), 1e-4 * n01(rng), 1e-4 * n01(rng)), {0, 0, 0}, opt,
              tpose.data() + f * 72 + s * 12);
  cal.calibrate_tpose(tpose.data(), 20);
  ASSERT_TRUE(cal.ready());
  for (int s = 0; s < 6; ++s) {
    for (int i = 0; i < 9; ++i) EXPECT_NEAR(cal.bone_offset(s)[i], t.R_sb[s][i], 1e-4) << "sensor " << s;
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(cal.acc_offset(s)[i], t.b[s][i], 1e-4) << "sensor " << s;
  }
  // Per frame: raw → body frame gives back the truth; to_model = normalize_imu(body).
  for (int f = 0; f < 50; ++f) {
    float raw[72], body[72], model[72], ref[72], want[72];
    for (int s = 0; s < 6; ++s) {
      const R3 R_wb = rrot(2.0);
      const std::array<double, 3> a_w = {5 * n01(rng), 5 * n01(rng), 5 * n01(rng)};
      reading(t, s, R_wb, a_w, opt, raw + s * 12);
      for (int i = 0; i < 3; ++i) want[s * 12 + i] = static_cast<float>(a_w[i]);
      for (int i = 0; i < 9; ++i) want[s * 12 + 3 + i] = static_cast<float>(R_wb[i]);
    }
    cal.to_body(raw, body, f);
    // T-pose tremor of 1e-4 rad limits the recovered offsets, hence 2e-4.
    for (int i = 0; i < 72; ++i) EXPECT_NEAR(body[i], want[i], 2e-4) << "frame " << f << " " << i;
    cal.to_model(raw, 30.f, model, f);
    normalize_imu(body, 1, 30.f, ref);
    for (int i = 0; i < 72; ++i) EXPECT_FLOAT_EQ(model[i], ref[i]);
  }
}

INSTANTIATE_TEST_SUITE_P(All, CalibrationKnown,
                         ::testing::Combine(::testing::Values(AccelUnit::MetersPerSecond2, AccelUnit::G),
                                            ::testing::Values(AccelFrame::World, AccelFrame::Device)),
                         [](const auto& info) {
                           // (no structured binding: its comma would split the macro argument)
                           return std::string(std::get<0>(info.param) == AccelUnit::G ? "g" : "mps2") + "_" +
                                  (std::get<1>(info.param) == AccelFrame::World ? "world" : "device");
                         });

TEST(Calibration, CustomTposeBonesAndBadInput) {
  Calibration cal;
  const float I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  float raw[72] = {};
  for (int s = 0; s < 6; ++s) raw[s * 12 + 3] = raw[s * 12 + 7] = raw[s * 12 + 11] = 1;
  EXPECT_THROW(cal.to_body(raw, raw), Error);        // not calibrated
  EXPECT_THROW(cal.calibrate_tpose(raw, 1), Error);  // not aligned
  const float bad[9] = {1, 0, 0, 0, 2, 0, 0, 0, 1};
  EXPECT_THROW(cal.align_world(bad, I), Error);
  cal.align_world(I, I);
  // T-pose bones rotated 90° about z for sensor 3: the offset is that rotation.
  float bones[54];
  for (int s = 0; s < 6; ++s) std::copy_n(I, 9, bones + s * 9);
  const float Rz[9] = {0, -1, 0, 1, 0, 0, 0, 0, 1};
  std::copy_n(Rz, 9, bones + 27);
  cal.calibrate_tpose(raw, 1, bones);
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(cal.bone_offset(3)[i], Rz[i], 1e-12);
  raw[2 * 12 + 1] = NAN;
  try {
    float out[72];
    cal.to_body(raw, out, 17);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame 17, sensor 2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace imutext
