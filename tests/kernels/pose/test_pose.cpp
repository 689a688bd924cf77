// Pose family: every variant of pose_variants() (unsupported ISAs skip) against the
// scalar references.
//
// rot6d_to_rotmat vs rot6d_to_rotmat_ref for n = 1…33 (every tail of 8 and 16) and
// n = 1200 (80 frames × 15 joints), on random 6D vectors, tiny-norm ones (‖·‖ ≈ 1e-13,
// under the 1e-12 clamp, and 1e-30, whose squares underflow to 0), zero vectors (whole
// or either half) and non-orthogonal ones (second half almost parallel to the first).
// The kernels use the reference's operations in its order, but the compiler contracts
// the reference's mul+add into FMAs, so a few ulp differ, amplified in b2 and b3 by the
// conditioning κ = ‖r[3:6]‖/‖u‖ of the projection (see condition()):
//   |R − ref| ≤ 8·ε·(1 + κ)·max(1, |ref|), ε = 2^-23.
// Output must be finite, and nothing past [n, 3, 3] is written.
//
// smooth vs smooth_ref for T = 1, 7, 80, 317, channels 138 and 1…17, window 15 and 1
// (and an even 14). Both sum in double; the running sum adds and subtracts, so
//   |y − ref| ≤ ε·|ref| + 4·T·2^-53·max|x|.
// Inputs have an offset (5 + U(−1, 1)) so that the running sum's cancellation matters.
#include <cfloat>
#include <cmath>
#include <ostream>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/pose/pose.h"
#include "tests/support/variant_test.h"

namespace imutext {

namespace {

enum class Kind { kRandom, kTiny, kUnderflow, kZero, kZeroFirst, kZeroSecond, kNearParallel, kMixed };

std::vector<float> make_r6(int n, Kind kind, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<float> r(static_cast<size_t>(n) * 6);
  for (int i = 0; i < n; ++i) {
    float* v = r.data() + static_cast<size_t>(i) * 6;
    for (int k = 0; k < 6; ++k) v[k] = 3.f * u(rng);
    Kind k = kind;
    if (kind == Kind::kMixed) k = static_cast<Kind>(i % 7);
    switch (k) {
      case Kind::kTiny:
        for (int j = 0; j < 6; ++j) v[j] *= 1e-13f;
        break;
      case Kind::kUnderflow:
        for (int j = 0; j < 6; ++j) v[j] *= 1e-30f;
        break;
      case Kind::kZero:
        for (int j = 0; j < 6; ++j) v[j] = 0.f;
        break;
      case Kind::kZeroFirst: v[0] = v[1] = v[2] = 0.f; break;
      case Kind::kZeroSecond: v[3] = v[4] = v[5] = 0.f; break;
      case Kind::kNearParallel:
        for (int j = 0; j < 3; ++j) v[3 + j] = 2.f * v[j] + 1e-4f * u(rng);
        break;
      default: break;
    }
  }
  return r;
}

// κ = ‖r[3:6]‖ / ‖u‖, u the second half minus its projection on the first (in double):
// b2 = u/‖u‖ amplifies the rounding of u, ε·‖r[3:6]‖, by 1/‖u‖.
double condition(const float* r) {
  const double n1 = std::max(std::sqrt(double(r[0]) * r[0] + double(r[1]) * r[1] + double(r[2]) * r[2]), 1e-12);
  const double d = (r[0] * double(r[3]) + r[1] * double(r[4]) + r[2] * double(r[5])) / (n1 * n1);
  double uu = 0, bb = 0;
  for (int i = 0; i < 3; ++i) uu += (r[3 + i] - d * r[i]) * (r[3 + i] - d * r[i]), bb += double(r[3 + i]) * r[3 + i];
  return std::sqrt(bb) / std::max(std::sqrt(uu), 1e-12);
}

void check_rot6d(const PoseVariant& v, int n, Kind kind, unsigned seed) {
  const std::vector<float> r6 = make_r6(n, kind, seed);
  std::vector<float> ref(static_cast<size_t>(n) * 9), y(static_cast<size_t>(n) * 9 + 16, 999.f);
  for (int i = 0; i < n; ++i) rot6d_to_rotmat_ref(r6.data() + 6 * i, ref.data() + 9 * i);
  v.rot6d(r6.data(), n, y.data());
  int bad = 0;
  for (size_t i = 0; i < ref.size(); ++i) {
    const float* r = r6.data() + (i / 9) * 6;
    const double tol = 8.0 * FLT_EPSILON * (1.0 + condition(r)) * std::max(1.0, std::fabs(double(ref[i])));
    const bool ok = std::isfinite(y[i]) && std::fabs(double(y[i]) - ref[i]) <= tol;
    if (!ok && ++bad <= 5)
      ADD_FAILURE() << v.name << " n=" << n << " kind=" << int(kind) << " vec " << i / 9 << " elem " << i % 9
                    << ": got " << y[i] << " ref " << ref[i];
  }
  EXPECT_EQ(bad, 0);
  for (size_t i = ref.size(); i < y.size(); ++i) ASSERT_EQ(y[i], 999.f) << v.name << " n=" << n;
}

void check_smooth(const PoseVariant& v, int T, int channels, int window, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  const size_t sz = static_cast<size_t>(T) * channels;
  std::vector<float> x(sz), ref(sz), y(sz + 16, 999.f);
  double amax = 0;
  for (float& f : x) f = 5.f + u(rng), amax = std::max(amax, std::fabs(double(f)));
  smooth_ref(x.data(), T, channels, window, ref.data());
  v.smooth(x.data(), T, channels, window, y.data());
  int bad = 0;
  for (size_t i = 0; i < sz; ++i) {
    const double tol = FLT_EPSILON * std::fabs(double(ref[i])) + 4.0 * T * std::ldexp(1.0, -53) * amax;
    if (!(std::fabs(double(y[i]) - ref[i]) <= tol) && ++bad <= 5)
      ADD_FAILURE() << v.name << " T=" << T << " C=" << channels << " w=" << window << " t=" << i / channels
                    << " c=" << i % channels << ": got " << y[i] << " ref " << ref[i];
  }
  EXPECT_EQ(bad, 0);
  for (size_t i = sz; i < y.size(); ++i) ASSERT_EQ(y[i], 999.f) << v.name;
}

class Pose : public VariantTest<PoseVariant> {};

TEST_P(Pose, Rot6dTails) {
  unsigned seed = 1;
  for (int n = 1; n <= 33; ++n)
    for (Kind k : {Kind::kRandom, Kind::kMixed}) check_rot6d(GetParam(), n, k, seed++);
}

TEST_P(Pose, Rot6dModelShape) {
  unsigned seed = 100;
  for (Kind k : {Kind::kRandom, Kind::kTiny, Kind::kUnderflow, Kind::kZero, Kind::kZeroFirst, Kind::kZeroSecond,
                 Kind::kNearParallel, Kind::kMixed})
    check_rot6d(GetParam(), 1200, k, seed++);
}

TEST_P(Pose, Rot6dZeroIsFinite) {
  const std::vector<float> r6(6 * 17, 0.f);
  std::vector<float> y(9 * 17);
  GetParam().rot6d(r6.data(), 17, y.data());
  for (float f : y) EXPECT_EQ(f, 0.f);  // 0 / 1e-12 = 0, as the reference
}

TEST_P(Pose, Smooth) {
  unsigned seed = 200;
  for (int T : {1, 7, 80, 317})
    for (int window : {15, 1, 14}) {
      check_smooth(GetParam(), T, 138, window, seed++);
      for (int c = 1; c <= 17; ++c) check_smooth(GetParam(), T, c, window, seed++);
    }
}

INSTANTIATE_VARIANTS(Pose, pose_variants());

}  // namespace
}  // namespace imutext
