#include "model/drivers/metrics.h"

#include <algorithm>
#include <cmath>

#include "imutext/error.h"

namespace imutext {

double relative_angle(const float* A, const float* B) {
  // M = Aᵀ B: cos θ = (tr M − 1)/2, sin θ = ‖vee(M − Mᵀ)‖/2.
  double M[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += static_cast<double>(A[k * 3 + i]) * B[k * 3 + j];
      M[i][j] = s;
    }
  const double c = (M[0][0] + M[1][1] + M[2][2] - 1) / 2;
  const double x = M[2][1] - M[1][2], y = M[0][2] - M[2][0], z = M[1][0] - M[0][1];
  return std::atan2(std::sqrt(x * x + y * y + z * z) / 2, c);
}

namespace {

constexpr double kDeg = 180.0 / M_PI;
constexpr double kFps = 60.0;

// Mean over joints of the jerk norm at frame t (t ≥ 3) of world-oriented positions.
double jerk(const float* pos, const float* root_rot, int64_t t, int J) {
  double sum = 0;
  static constexpr double kCoef[4] = {1, -3, 3, -1};  // p(t) − 3p(t−1) + 3p(t−2) − p(t−3)
  for (int j = 0; j < J; ++j) {
    double d[3] = {0, 0, 0};
    for (int k = 0; k < 4; ++k) {
      const float* R = root_rot + (t - k) * 9;
      const float* p = pos + ((t - k) * J + j) * 3;
      for (int r = 0; r < 3; ++r)
        d[r] += kCoef[k] * (R[r * 3] * double(p[0]) + R[r * 3 + 1] * double(p[1]) + R[r * 3 + 2] * double(p[2]));
    }
    sum += std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) * kFps * kFps * kFps;
  }
  return sum / J;
}

}  // namespace

std::vector<PoseMetrics> pose_metrics(int64_t L, const std::vector<int>& joints, const float* rot_pred,
                                      const float* rot_true, const float* pos_pred, const float* pos_true,
                                      const float* root_rot, const int32_t* kind, int kinds, int64_t first) {
  const int J = static_cast<int>(joints.size());
  std::vector<int> sip;
  for (int smpl : {1, 2, 16, 17}) {
    const auto it = std::find(joints.begin(), joints.end(), smpl);
    if (it == joints.end()) throw Error("pose_metrics: the joints lack SMPL joint " + std::to_string(smpl) + " (SIP)");
    sip.push_back(static_cast<int>(it - joints.begin()));
  }
  std::vector<PoseMetrics> m(kinds + 1);
  for (int64_t t = std::max<int64_t>(first, 0); t < L; ++t) {
    if (kind[t] < 0 || kind[t] >= kinds)
      throw Error("pose_metrics: frame " + std::to_string(t) + " has kind " + std::to_string(kind[t]) +
                  ", outside [0, " + std::to_string(kinds) + ")");
    std::vector<double> a(J);
    double ang_sum = 0, pos_sum = 0, sip_sum = 0;
    for (int j = 0; j < J; ++j) {
      a[j] = relative_angle(rot_pred + (t * J + j) * 9, rot_true + (t * J + j) * 9) * kDeg;
      ang_sum += a[j];
      const float* p = pos_pred + (t * J + j) * 3;
      const float* q = pos_true + (t * J + j) * 3;
      const double dx = p[0] - double(q[0]), dy = p[1] - double(q[1]), dz = p[2] - double(q[2]);
      pos_sum += std::sqrt(dx * dx + dy * dy + dz * dz) * 100;
    }
    for (int j : sip) sip_sum += a[j];
    for (PoseMetrics* x : {&m[kind[t]], &m[kinds]}) {
      x->frames += 1;
      x->sip_deg += sip_sum / sip.size();
      x->ang_deg += ang_sum / J;
      x->pos_cm += pos_sum / J;
      if (t - first >= 3) {
        x->jitter_frames += 1;
        x->jitter += jerk(pos_pred, root_rot, t, J);
        x->jitter_true += jerk(pos_true, root_rot, t, J);
      }
    }
  }
  for (PoseMetrics& x : m) {
    if (x.frames) x.sip_deg /= x.frames, x.ang_deg /= x.frames, x.pos_cm /= x.frames;
    if (x.jitter_frames) x.jitter /= x.jitter_frames, x.jitter_true /= x.jitter_frames;
  }
  return m;
}

}  // namespace imutext
