#include "model/graph/preprocess.h"

#include <cmath>

#include "model/io/config.h"

namespace imutext {

void normalize_imu(const float* raw, int64_t frames, float acc_scale, float* out) {
  for (int64_t t = 0; t < frames; ++t) {
    const float* f = raw + t * Config::imu_floats();
    float* o = out + t * Config::imu_floats();
    const float* a0 = f;      // root acceleration
    const float* R0 = f + 3;  // root rotation, row-major
    for (int s = 0; s < 6; ++s) {
      const float* a = f + s * 12;
      const float* R = a + 3;
      float* oa = o + s * 12;
      float* oR = oa + 3;
      for (int i = 0; i < 3; ++i) {
        // (R0ᵀ v)_i = Σ_k R0[k][i] v_k
        double acc = 0.0;
        for (int k = 0; k < 3; ++k) acc += static_cast<double>(R0[k * 3 + i]) * (s == 0 ? a[k] : a[k] - a0[k]);
        oa[i] = static_cast<float>(acc / acc_scale);
      }
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          if (s == 0) {
            oR[i * 3 + j] = R[i * 3 + j];
            continue;
          }
          double acc = 0.0;
          for (int k = 0; k < 3; ++k) acc += static_cast<double>(R0[k * 3 + i]) * R[k * 3 + j];
          oR[i * 3 + j] = static_cast<float>(acc);
        }
    }
  }
}

namespace {
double divisor(int k, int d) { return std::pow(10000.0, 2.0 * k / d); }
}  // namespace

std::vector<double> sinusoid_divisors(int d) {
  std::vector<double> v(static_cast<size_t>(d / 2));
  for (int k = 0; k < d / 2; ++k) v[k] = divisor(k, d);
  return v;
}

void sinusoid(double t, int d, float* out, bool accumulate, const double* divisors) {
  for (int k = 0; 2 * k < d; ++k) {
    const double arg = t / (divisors ? divisors[k] : divisor(k, d));
    const float s = static_cast<float>(std::sin(arg)), c = static_cast<float>(std::cos(arg));
    if (accumulate) {
      out[2 * k] += s;
      out[2 * k + 1] += c;
    } else {
      out[2 * k] = s;
      out[2 * k + 1] = c;
    }
  }
}

}  // namespace imutext
