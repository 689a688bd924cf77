// Activation family: every variant of activation_variants() (f32-vact-avx512, -avx2,
// -scalar; unsupported ISAs skip) against double precision over a sweep of the float
// range: every 1021st bit pattern of each sign (both signs, normal, denormal, ±inf, NaN),
// a dense grid on [−110, 110] (step 2^-10), and the special values ±0, denormals,
// ±20 (the softplus threshold), ±88, ±1e4, ±FLT_MAX.
//
// Bounds (asserted; the measured maxima are printed):
//   exp         |y − e^x| ≤ 2 ulp(e^x) in the normal range, ≤ 1 denormal step below
//   GELU        |y − GELU(x)| ≤ 4e-7 absolute (and y = x exactly for x ≥ 16); every float
//               with 0.5 ≤ |x| < 8, where GELU bends, in GeluEveryFloatWhereItBends
//   erf         |y − erf(x)| ≤ 1e-6 absolute (ErfGeluDenseSweep, with GELU again)
//   softplus    |y − sp(x)| ≤ 3e-7·sp(x) + 2^-148   (≈ 2.5 ulp relative)
//   quick_gelu  |y − qg(x)| ≤ 4.8e-7·|qg(x)| + |x|·2^-148 + 2^-149  (≈ 4 ulp; the second term is
//               the denormal e^(−1.702|x|) for x < −51, the third a denormal result)
// NaN → NaN for all; infinities as the double formulas (GELU(−inf) = NaN = qg(−inf)).
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/activation/activation.h"
#include "tests/support/variant_test.h"

namespace imutext {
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
    for (float x : {0.f,         std::numeric_limits<float>::denorm_min(),
                    1e-40f,      FLT_MIN,
                    1e-30f,      1e-8f,
                    0.5f,        1.f,
                    19.999998f,  20.f,
                    20.000002f,  87.3f,
                    88.f,        88.72f,
                    88.7228394f, 89.f,
                    103.9f,      104.f,
                    1e4f,        FLT_MAX,
                    inf})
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

class Activation : public VariantTest<ActivationVariant> {};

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
    ASSERT_LE(e, 4e-7) << v.name << " x=" << x[i] << " y=" << y[i] << " ref=" << r;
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

// Every float of both signs with 0.5 ≤ |x| < 8 (4 binades, 6.7e7 values: where the
// piecewise polynomial's segments and the tail cut-off at 5.5 are), against the double
// formula: ≤ 4e-7 absolute.
TEST_P(Activation, GeluEveryFloatWhereItBends) {
  const ActivationVariant& v = GetParam();
  constexpr uint32_t lo = 0x3F000000u, hi = 0x41000000u;  // 0.5, 8
  std::vector<float> x(1 << 20), y;
  double worst = 0;
  float worst_at = 0;
  for (uint32_t sign : {0u, 0x80000000u})
    for (uint32_t b = lo; b < hi; b += static_cast<uint32_t>(x.size())) {
      for (size_t i = 0; i < x.size(); ++i) x[i] = from_bits(sign | (b + static_cast<uint32_t>(i)));
      y = x;
      v.gelu(y.data(), static_cast<int>(y.size()));
      for (size_t i = 0; i < x.size(); ++i) {
        const double d = x[i], e = std::fabs(y[i] - 0.5 * d * (1.0 + std::erf(d * 0.70710678118654752440)));
        if (e > worst) worst = e, worst_at = x[i];
      }
    }
  std::printf("[%s] gelu, every float with 0.5 <= |x| < 8: max abs error %.3g at x = %.9g\n", v.name.data(), worst,
              worst_at);
  EXPECT_LE(worst, 4e-7) << v.name << " at x = " << worst_at;
}

// The erf and GELU of the GEMM epilogue, max abs error vs double: every 4099th bit
// pattern (all exponents: denormals, large values, inf/NaN codes), a dense grid on
// [−10, 10] (step 5e-5) and special values; then odd lengths in place (1e-6 absolute,
// the element past the end untouched).
std::vector<float> erf_gelu_sweep() {
  std::vector<float> v;
  for (uint64_t bits = 0; bits <= 0xFFFFFFFFull; bits += 4099) v.push_back(from_bits(static_cast<uint32_t>(bits)));
  for (int i = -200000; i <= 200000; ++i) v.push_back(i * 5e-5f);
  const float special[] = {0.f,
                           -0.f,
                           FLT_MIN,
                           -FLT_MIN,
                           FLT_TRUE_MIN,
                           -FLT_TRUE_MIN,
                           FLT_MAX,
                           -FLT_MAX,
                           1e30f,
                           -1e30f,
                           8.f,
                           -8.f,
                           5.9f,
                           -5.9f,
                           std::numeric_limits<float>::infinity(),
                           -std::numeric_limits<float>::infinity(),
                           std::numeric_limits<float>::quiet_NaN(),
                           -std::numeric_limits<float>::quiet_NaN()};
  v.insert(v.end(), std::begin(special), std::end(special));
  return v;
}

TEST_P(Activation, ErfGeluDenseSweep) {
  const ActivationVariant& v = GetParam();
  const std::vector<float> x = erf_gelu_sweep();
  std::vector<float> g = x, f = x;
  v.gelu(g.data(), static_cast<int>(g.size()));
  v.erf(f.data(), static_cast<int>(f.size()));
  double gelu_max = 0, erf_max = 0;
  float gelu_at = 0, erf_at = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double d = x[i];
    const double ge = 0.5 * d * (1.0 + std::erf(d * 0.70710678118654752440));
    const double er = std::erf(d);
    if (std::isnan(x[i])) {
      EXPECT_TRUE(std::isnan(g[i]) && std::isnan(f[i])) << v.name << ": NaN must propagate";
      continue;
    }
    if (std::isinf(x[i])) {
      EXPECT_EQ(f[i], static_cast<float>(er)) << v.name;
      if (x[i] > 0)
        EXPECT_EQ(g[i], x[i]) << v.name;
      else
        EXPECT_TRUE(std::isnan(g[i])) << v.name << ": −inf·0, as gelu_ref";
      continue;
    }
    const double eg = std::fabs(g[i] - ge), ef = std::fabs(f[i] - er);
    if (!(eg <= gelu_max)) gelu_max = eg, gelu_at = x[i];
    if (!(ef <= erf_max)) erf_max = ef, erf_at = x[i];
    if (x[i] == 0.f) EXPECT_EQ(std::signbit(g[i]), std::signbit(x[i])) << v.name << ": sign of zero";
  }
  std::printf(
      "[%s] max |gelu − GELU(double)| = %.3g at x = %.9g; max |erf − erf(double)| = %.3g at x = %.9g (%zu points)\n",
      v.name.data(), gelu_max, gelu_at, erf_max, erf_at, x.size());
  EXPECT_LE(gelu_max, 4e-7) << v.name;
  EXPECT_LE(erf_max, 1e-6) << v.name;
  std::mt19937 rng(12);
  std::uniform_real_distribution<float> u(-4.f, 4.f);
  for (int n : {1, 7, 15, 16, 17, 33}) {
    std::vector<float> a(n + 1);
    for (float& e : a) e = u(rng);
    std::vector<float> y = a;
    v.gelu(y.data(), n);
    for (int i = 0; i < n; ++i) EXPECT_NEAR(y[i], gelu_ref(a[i]), 1e-6) << v.name << " n=" << n;
    EXPECT_EQ(y[n], a[n]) << v.name << " n=" << n;
  }
}

INSTANTIATE_VARIANTS(Activation, activation_variants());

}  // namespace
}  // namespace imutext
