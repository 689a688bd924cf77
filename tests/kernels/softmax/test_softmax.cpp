// Softmax family: every variant of softmax_variants() (unsupported ISAs skip) against softmax_ref (double) on rows of
// length 0…70, 77, 128, 1000, with −inf entries, all −inf, and wide logit ranges.
// Tolerance per entry: |p − ref| ≤ (n + 8 + |x_i − max|)·ε·ref + 1e-37, ε = 2^-23:
// the float sum (n terms), the vector exp (≤ 2 ulp) and the scale, plus the rounding of
// x − max in float, whose absolute error ε·|x − max| becomes a relative error of e^(·).
#include <cfloat>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/softmax/softmax.h"
#include "tests/support/variant_test.h"

namespace imutext {

namespace {

constexpr float kNegInf = -std::numeric_limits<float>::infinity();

class Softmax : public VariantTest<SoftmaxVariant> {};

void check(const SoftmaxVariant& v, const std::vector<float>& x) {
  const int n = static_cast<int>(x.size());
  std::vector<float> ref = x, buf(n + 2, 555.f);
  softmax_ref(ref.data(), n);
  std::copy(x.begin(), x.end(), buf.begin() + 1);
  v.run(buf.data() + 1, n);
  ASSERT_EQ(buf[0], 555.f);
  ASSERT_EQ(buf[n + 1], 555.f);
  float mx = kNegInf;
  for (float f : x) mx = std::max(mx, f);
  for (int i = 0; i < n; ++i) {
    const float y = buf[i + 1];
    if (x[i] == kNegInf || mx == kNegInf) {
      ASSERT_EQ(y, 0.f) << v.name << " n=" << n << " i=" << i;  // exactly 0
      continue;
    }
    const double tol = (n + 8 + std::fabs(double(x[i]) - mx)) * FLT_EPSILON * ref[i] + 1e-37;
    ASSERT_NEAR(y, ref[i], tol) << v.name << " n=" << n << " i=" << i << " x=" << x[i];
  }
}

TEST_P(Softmax, MatchesReference) {
  const SoftmaxVariant& v = GetParam();
  std::mt19937 rng(7);
  std::vector<int> sizes;
  for (int n = 0; n <= 70; ++n) sizes.push_back(n);
  for (int n : {77, 128, 1000}) sizes.push_back(n);
  for (int n : sizes)
    for (float scale : {1.f, 10.f, 60.f}) {
      std::uniform_real_distribution<float> d(-scale, scale);
      std::vector<float> x(n);
      for (float& f : x) f = d(rng);
      check(v, x);
      for (int i = 0; i < n; i += 3) x[i] = kNegInf;  // masked entries
      check(v, x);
    }
}

TEST_P(Softmax, AllMaskedAndSingle) {
  const SoftmaxVariant& v = GetParam();
  for (int n : {1, 5, 16, 17, 33}) check(v, std::vector<float>(n, kNegInf));
  std::vector<float> one(20, kNegInf);
  one[13] = 3.f;  // a single live key gets weight exactly 1
  std::vector<float> y = one;
  v.run(y.data(), 20);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(y[i], i == 13 ? 1.f : 0.f);
  std::vector<float> big = {1e4f, -1e4f, 88.f, -FLT_MAX, 1e4f};
  check(v, big);
}

// exp_softmax: a weight under e^−86 of the row's largest is exactly 0, never a
// denormal (denormal results cost a microcode assist per vector op on this core), the
// ones just above are normal and match the reference; a NaN logit stays NaN.
TEST_P(Softmax, TinyWeightsAreZeroNotDenormalNaNPropagates) {
  const SoftmaxVariant& v = GetParam();
  for (int n : {5, 16, 20, 33}) {
    std::vector<float> x(n);
    for (int i = 0; i < n; ++i) x[i] = -6.f * static_cast<float>(i);  // 0, −6, …, down to −192
    std::vector<float> ref = x;
    softmax_ref(ref.data(), n);
    std::vector<float> y = x;
    v.run(y.data(), n);
    for (int i = 0; i < n; ++i) {
      EXPECT_FALSE(std::fpclassify(y[i]) == FP_SUBNORMAL) << v.name << " i=" << i << " y=" << y[i];
      if (x[i] < -86.f)
        EXPECT_EQ(y[i], 0.f) << v.name << " i=" << i;
      else
        EXPECT_NEAR(y[i], ref[i], 1e-6 * ref[i] + 1e-37) << v.name << " i=" << i;
    }
    x[n / 2] = std::nanf("");
    v.run(x.data(), n);
    EXPECT_TRUE(std::isnan(x[n / 2])) << v.name << " n=" << n;
  }
}

INSTANTIATE_VARIANTS(Softmax, softmax_variants());

// softmax_variant(isa) resolves a variant of that ISA for every ISA.
TEST(SoftmaxTable, LookupPerIsa) {
  for (Isa isa : kAllIsas) {
    if (isa_compiled(isa))
      EXPECT_EQ(softmax_variant(isa).isa, isa);
    else
      EXPECT_THROW(softmax_variant(isa), std::invalid_argument) << isa_name(isa);
  }
}

}  // namespace
}  // namespace imutext
