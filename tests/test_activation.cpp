// Activation family: every supported variant (activation_variants(): avx512, avx2 and
// scalar on an AVX-512 machine) against double precision over a sweep of the float
// range: every 1021st bit pattern of each sign (both signs, normal, denormal, ±inf, NaN),
// a dense grid on [−110, 110] (step 2^-10), and the special values ±0, denormals,
// ±20 (the softplus threshold), ±88, ±1e4, ±FLT_MAX.
//
// Bounds (asserted; the measured maxima are printed):
//   exp         |y − e^x| ≤ 2 ulp(e^x) in the normal range, ≤ 1 denormal step below
//   GELU        |y − GELU(x)| ≤ 1e-6 absolute (and y = x exactly for x ≥ 16)
//   softplus    |y − sp(x)| ≤ 3e-7·sp(x) + 2^-148   (≈ 2.5 ulp relative)
//   quick_gelu  |y − qg(x)| ≤ 4.8e-7·|qg(x)| + |x|·2^-148 + 2^-149  (≈ 4 ulp; the second term is
//               the denormal e^(−1.702|x|) for x < −51, the third a denormal result)
// NaN → NaN for all; infinities as the double formulas (GELU(−inf) = NaN = qg(−inf)).
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

#include "kernels/activation/activation.h"

namespace imutext {

// gtest prints the parameter with this (found by ADL): ctest shows the variant's name.
void PrintTo(const ActivationVariant& v, std::ostream* os) { *os << v.name; }

namespace {

float from_bits(uint32_t u) {
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

std::vector<float> sweep() {
  std::vector<float> v;
  for (uint64_t u = 0; u < (1ull << 32); u += 1021) v.push_back(from_bits(static_cast<uint32_t>(u)));
  for (double x = -110.0; x <= 110.0; x += 1.0 / 1024) v.push_back(static_cast<float>(x));
  const float inf = std::numeric_limits<float>::infinity();
  for (float s : {1.f, -1.f})
    for (float x : {0.f, std::numeric_limits<float>::denorm_min(), 1e-40f, FLT_MIN, 1e-30f, 1e-8f,
                    0.5f, 1.f, 19.999998f, 20.f, 20.000002f, 87.3f, 88.f, 88.72f, 88.7228394f, 89.f,
                    103.9f, 104.f, 1e4f, FLT_MAX, inf})
      v.push_back(s * x);
  v.push_back(std::numeric_limits<float>::quiet_NaN());
  v.push_back(-std::numeric_limits<float>::quiet_NaN());
  return v;
}

double ulp_of(double r) {  // float ulp at |r| (normal range), 2^-149 below
  const double a = std::fabs(r);
  if (a < FLT_MIN) return std::ldexp(1.0, -149);
  int e;
  std::frexp(a, &e);
  return std::ldexp(1.0, e - 24);
}

bool same_special(float y, double r) {  // NaN/inf agreement; true if handled
  if (std::isnan(r)) return std::isnan(y);
  if (std::isinf(r)) return y == static_cast<float>(r);
  return false;
}

class Activation : public ::testing::TestWithParam<ActivationVariant> {};

TEST_P(Activation, ExpError) {
  const ActivationVariant& v = GetParam();
  const auto x = sweep();
  std::vector<float> y(x.size());
  v.exp(x.data(), y.data(), static_cast<int>(x.size()));
  double max_ulp = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double r = std::exp(static_cast<double>(x[i]));
    if (std::isnan(r) || std::isinf(r) || r > FLT_MAX) {
      ASSERT_TRUE(std::isnan(r) ? std::isnan(y[i]) : std::isinf(y[i])) << v.name << " x=" << x[i] << " y=" << y[i];
      continue;
    }
    const double e = std::fabs(y[i] - r) / ulp_of(r);
    if (e > max_ulp) max_ulp = e;
    ASSERT_LE(e, 2.0) << v.name << " x=" << x[i] << " y=" << y[i] << " ref=" << r;
  }
  std::printf("[%s] exp: max error %.3f ulp over %zu points\n", v.name.data(), max_ulp, x.size());
}

TEST_P(Activation, GeluError) {
  const ActivationVariant& v = GetParam();
  auto x = sweep();
  std::vector<float> y = x;
  v.gelu(y.data(), static_cast<int>(y.size()));
  double max_abs = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double d = x[i], r = 0.5 * d * (1.0 + std::erf(d * 0.70710678118654752440));
    if (std::isnan(d) || std::isinf(d)) {
      ASSERT_TRUE(same_special(y[i], r)) << v.name << " x=" << x[i] << " y=" << y[i];
      continue;
    }
    const double e = std::fabs(y[i] - r);
    if (e > max_abs) max_abs = e;
    ASSERT_LE(e, 1e-6) << v.name << " x=" << x[i] << " y=" << y[i] << " ref=" << r;
    if (x[i] >= 16.f) ASSERT_EQ(y[i], x[i]);
  }
  std::printf("[%s] gelu: max abs error %.3g\n", v.name.data(), max_abs);
}

TEST_P(Activation, SoftplusError) {
  const ActivationVariant& v = GetParam();
  const auto x = sweep();
  for (float floor : {0.f, 1e-4f}) {
    std::vector<float> y = x;
    v.softplus_floor(y.data(), static_cast<int>(y.size()), floor);
    double max_rel = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      const double d = x[i];
      const double sp = d > 20.0 ? d : std::log1p(std::exp(d));
      if (std::isnan(d) || std::isinf(d)) {
        ASSERT_TRUE(std::isnan(d) ? std::isnan(y[i]) : y[i] == static_cast<float>(sp + floor))
            << v.name << " x=" << x[i] << " y=" << y[i];
        continue;
      }
      const double r = sp + floor;
      const double e = std::fabs(y[i] - r);
      const double rel = e / std::max(std::fabs(r), 1e-300);
      if (std::fabs(r) > 1e-30 && rel > max_rel) max_rel = rel;
      ASSERT_LE(e, 3e-7 * std::fabs(r) + std::ldexp(1.0, -148))
          << v.name << " floor=" << floor << " x=" << x[i] << " y=" << y[i] << " ref=" << r;
    }
    std::printf("[%s] softplus+%g: max rel error %.3g\n", v.name.data(), floor, max_rel);
  }
}

TEST_P(Activation, QuickGeluError) {
  const ActivationVariant& v = GetParam();
  const auto x = sweep();
  std::vector<float> y = x;
  v.quick_gelu(y.data(), static_cast<int>(y.size()));
  double max_rel = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double d = x[i], r = d / (1.0 + std::exp(-1.702 * d));
    if (std::isnan(d) || std::isinf(d)) {
      ASSERT_TRUE(same_special(y[i], r)) << v.name << " x=" << x[i] << " y=" << y[i];
      continue;
    }
    const double e = std::fabs(y[i] - r);
    if (std::fabs(r) > 1e-30 && e / std::fabs(r) > max_rel) max_rel = e / std::fabs(r);
    ASSERT_LE(e, 4.8e-7 * std::fabs(r) + std::fabs(d) * std::ldexp(1.0, -148) + std::ldexp(1.0, -149))
        << v.name << " x=" << x[i] << " y=" << y[i] << " ref=" << r;
  }
  std::printf("[%s] quick_gelu: max rel error %.3g\n", v.name.data(), max_rel);
}

// Tails and in-place semantics: lengths 0…40 leave the neighbours untouched and match
// the array result element by element.
TEST_P(Activation, TailsInPlace) {
  const ActivationVariant& v = GetParam();
  for (int n = 0; n <= 40; ++n) {
    std::vector<float> buf(n + 2, 777.f), x(n);
    for (int i = 0; i < n; ++i) x[i] = std::sin(1.3f * i) * 6.f;
    for (int op = 0; op < 3; ++op) {
      std::copy(x.begin(), x.end(), buf.begin() + 1);
      buf[0] = buf[n + 1] = 777.f;
      float* p = buf.data() + 1;
      if (op == 0) v.gelu(p, n);
      if (op == 1) v.quick_gelu(p, n);
      if (op == 2) v.softplus_floor(p, n, 1e-4f);
      EXPECT_EQ(buf[0], 777.f);
      EXPECT_EQ(buf[n + 1], 777.f);
      for (int i = 0; i < n; ++i) {
        const float r = op == 0 ? gelu_ref(x[i]) : op == 1 ? quick_gelu_ref(x[i]) : softplus_ref(x[i]) + 1e-4f;
        EXPECT_NEAR(p[i], r, 1e-6f * (1.f + std::fabs(r))) << v.name << " op " << op << " n " << n;
      }
    }
  }
}

std::vector<ActivationVariant> supported() {
  std::vector<ActivationVariant> out;
  for (const auto& v : activation_variants())
    if (v.supported()) out.push_back(v);
  return out;
}
INSTANTIATE_TEST_SUITE_P(All, Activation, ::testing::ValuesIn(supported()),
                         [](const auto& info) { return std::string(info.param.name.substr(11)); });

TEST(ActivationDispatch, EntryPointsMatchBestVariant) {
  std::vector<float> a(100), b;
  for (int i = 0; i < 100; ++i) a[i] = (i - 50) * 0.37f;
  b = a;
  gelu(b.data(), 100);
  for (int i = 0; i < 100; ++i) EXPECT_NEAR(b[i], gelu_ref(a[i]), 1e-6f);
  b = a;
  quick_gelu(b.data(), 100);
  for (int i = 0; i < 100; ++i) EXPECT_NEAR(b[i], quick_gelu_ref(a[i]), 1e-5f);
  b = a;
  softplus_floor(b.data(), 100, 1e-4f);
  for (int i = 0; i < 100; ++i) EXPECT_NEAR(b[i], softplus_ref(a[i]) + 1e-4f, 1e-5f);
}

}  // namespace
}  // namespace imutext
