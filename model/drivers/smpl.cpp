#include "model/drivers/smpl.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

#include "imutext/error.h"
#include "model/drivers/stream.h"

namespace imutext::smpl {

const std::array<int, kJoints> kParent = {-1, 0, 0, 0,  1,  2,  3,  4,  5,  6,  7,  8,
                                          9,  9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21};
const std::array<const char*, kJoints> kName = {
    "Pelvis",     "L_Hip",      "R_Hip",   "Spine1",  "L_Knee",  "R_Knee",   "Spine2",   "L_Ankle",
    "R_Ankle",    "Spine3",     "L_Foot",  "R_Foot",  "Neck",    "L_Collar", "R_Collar", "Head",
    "L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist",  "L_Hand",   "R_Hand"};
const Skeleton kOffset = {{
    {0.0, 0.0, 0.0},
    {0.05858135, -0.08228004, -0.01766408},
    {-0.06030973, -0.09051332, -0.01354254},
    {0.00443945, 0.12440352, -0.03838522},
    {0.04345142, -0.38646945, 0.008037},
    {-0.04325663, -0.38368791, -0.00484304},
    {0.00448844, 0.1379564, 0.02682033},
    {-0.01479032, -0.42687458, -0.037428},
    {0.01905555, -0.4200455, -0.03456167},
    {-0.00226458, 0.05603239, 0.00285505},
    {0.04105436, -0.06028581, 0.12204243},
    {-0.03483987, -0.06210566, 0.13032329},
    {-0.0133902, 0.21163553, -0.03346758},
    {0.07170245, 0.11399969, -0.01889817},
    {-0.08295366, 0.11247234, -0.02370739},
    {0.01011321, 0.08893734, 0.05040987},
    {0.12292141, 0.04520509, -0.019046},
    {-0.11322832, 0.04685326, -0.00847207},
    {0.2553319, -0.01564902, -0.02294649},
    {-0.26012748, -0.01436928, -0.03126873},
    {0.26570925, 0.01269811, -0.00737473},
    {-0.26910836, 0.00679372, -0.00602676},
    {0.08669055, -0.01063603, -0.01559429},
    {-0.0887537, -0.00865157, -0.01010708},
}};

namespace {
// c = a · b (3×3 row-major); ta: use aᵀ.
void mul(const double* a, const double* b, double* c, bool ta = false) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += (ta ? a[k * 3 + i] : a[i * 3 + k]) * b[k * 3 + j];
      c[i * 3 + j] = s;
    }
}
constexpr double kIdentity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
}  // namespace

double rest_height(const Skeleton& offset) {
  double y[kJoints] = {0}, lowest = 0;
  for (int j = 1; j < kJoints; ++j) y[j] = y[kParent[j]] + offset[j][1], lowest = std::min(lowest, y[j]);
  return -lowest;
}

Motion build_motion(const Config& cfg, const float* rotmat, const float* root, const float* root_vel, int64_t L,
                    const Skeleton& skeleton, const double* start) {
  const int J = cfg.num_joints();
  for (int k = 0; k < J; ++k)
    if (cfg.joints[k] < 1 || cfg.joints[k] >= kJoints)
      throw Error("smpl: config joint " + std::to_string(cfg.joints[k]) + " is not an SMPL joint 1..23");
  // The inputs as every entry point checks readings: rotations orthonormal (a NaN or zero
  // one made NaN poses), velocities finite; the message names frame and joint.
  const auto check_rotation = [](const float* R, int64_t t, const std::string& what) {
    double worst = 0, det = 0;
    if (!rotation_ok(R, worst, det)) {
      char buf[160];
      std::snprintf(buf, sizeof buf, ": not a rotation (max|R^T R - I| = %.3g, det = %.3g; need <= %.0e and > 0)",
                    worst, det, static_cast<double>(kRotationTolerance));
      throw Error("smpl: frame " + std::to_string(t) + ", " + what + buf);
    }
  };
  for (int64_t t = 0; t < L; ++t) {
    check_rotation(root + t * 9, t, "root_rotmat");
    for (int k = 0; k < J; ++k)
      check_rotation(rotmat + (t * J + k) * 9, t,
                     "rotmat joint " + std::to_string(k) + " (SMPL " + std::to_string(cfg.joints[k]) + ")");
    for (int i = 0; i < 3; ++i)
      if (!std::isfinite(root_vel[t * 3 + i]))
        throw Error("smpl: frame " + std::to_string(t) + ", root_vel[" + std::to_string(i) + "] is not finite");
  }
  for (int j = 0; j < kJoints; ++j)
    for (int i = 0; i < 3; ++i)
      if (!std::isfinite(skeleton[j][i]) || std::abs(skeleton[j][i]) > 10)
        throw Error("smpl: skeleton offset of joint " + std::to_string(j) + " (" + kName[j] +
                    ") is not a finite length within 10 m");
  if (start)
    for (int i = 0; i < 3; ++i)
      if (!std::isfinite(start[i])) throw Error("smpl: the start position is not finite");
  Motion m;
  m.frames = L;
  m.offset = skeleton;
  m.local.assign(static_cast<size_t>(L) * kJoints * 9, 0.0);
  m.global.assign(m.local.size(), 0.0);
  m.trans.assign(static_cast<size_t>(L) * 3, 0.0);
  if (start)
    std::copy_n(start, 3, m.trans.begin());
  else
    m.trans[1] = rest_height(skeleton);
  for (int64_t t = 0; t < L; ++t) {
    // Rotations in the pelvis frame: identity for the pelvis, the regressed ones, and
    // for the rest their parent's (identity local).
    double rel[kJoints][9];
    bool have[kJoints] = {};
    std::copy_n(kIdentity, 9, rel[0]);
    have[0] = true;
    for (int k = 0; k < J; ++k) {
      const int j = cfg.joints[k];
      for (int i = 0; i < 9; ++i) rel[j][i] = rotmat[(t * J + k) * 9 + i];
      have[j] = true;
    }
    for (int j = 1; j < kJoints; ++j)  // parents precede children in SMPL order
      if (!have[j]) std::copy_n(rel[kParent[j]], 9, rel[j]);
    double R_root[9];
    for (int i = 0; i < 9; ++i) R_root[i] = root[t * 9 + i];
    double* local = m.local.data() + t * kJoints * 9;
    double* global = m.global.data() + t * kJoints * 9;
    for (int j = 0; j < kJoints; ++j) {
      mul(R_root, rel[j], global + j * 9);
      if (j == 0)
        std::copy_n(R_root, 9, local);
      else
        mul(rel[kParent[j]], rel[j], local + j * 9, /*ta=*/true);
    }
    if (t + 1 < L)
      for (int i = 0; i < 3; ++i) {
        double v = 0;
        for (int k = 0; k < 3; ++k) v += R_root[i * 3 + k] * root_vel[t * 3 + k];
        m.trans[(t + 1) * 3 + i] = m.trans[t * 3 + i] + v / kFps;
      }
  }
  return m;
}

void forward_kinematics(const double* global, const double* trans, const Skeleton& offset, double* pos) {
  for (int i = 0; i < 3; ++i) pos[i] = trans[i];
  for (int j = 1; j < kJoints; ++j) {
    const int p = kParent[j];
    for (int i = 0; i < 3; ++i) {
      double s = pos[p * 3 + i];
      for (int k = 0; k < 3; ++k) s += global[p * 9 + i * 3 + k] * offset[j][k];
      pos[j * 3 + i] = s;
    }
  }
}

void axis_angle(const double* R, double* aa) {
  // R = I + sinθ K + (1 − cosθ) K², K = [u]×: the skew part gives 2 sinθ u, the trace
  // 1 + 2 cosθ; atan2 of the two keeps θ accurate at every angle.
  const double w[3] = {R[7] - R[5], R[2] - R[6], R[3] - R[1]};
  const double s = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  const double c = (R[0] + R[4] + R[8] - 1) / 2;
  const double angle = std::atan2(s / 2, c);
  if (c >= 0) {  // θ ≤ π/2: the skew part is large relative to rounding (or θ ≈ 0: aa ≈ w/2)
    const double k = s > 1e-12 ? angle / s : 0.5;
    for (int i = 0; i < 3; ++i) aa[i] = w[i] * k;
    return;
  }
  // θ > π/2: sinθ may vanish; the symmetric part (R + Rᵀ)/2 − cosθ I = (1 − cosθ) u uᵀ
  // gives u up to sign (its largest column), the skew part the sign.
  double u[3] = {}, best = -1;
  for (int col = 0; col < 3; ++col) {
    double v[3];
    for (int i = 0; i < 3; ++i) v[i] = (R[i * 3 + col] + R[col * 3 + i]) / 2 - (i == col ? c : 0);
    const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (n > best) best = n, u[0] = v[0] / n, u[1] = v[1] / n, u[2] = v[2] / n;
  }
  if (u[0] * w[0] + u[1] * w[1] + u[2] * w[2] < 0)
    for (double& x : u) x = -x;
  for (int i = 0; i < 3; ++i) aa[i] = u[i] * angle;
}

void euler_zyx_degrees(const double* R, double* zyx) {
  // R = Rz(a) Ry(b) Rx(c): R20 = −sin b, R21 = cos b sin c, R22 = cos b cos c,
  // R10 = sin a cos b, R00 = cos a cos b.
  const double deg = 180.0 / std::numbers::pi;
  const double sb = std::clamp(-R[6], -1.0, 1.0);
  const double b = std::asin(sb);
  double a, c;
  if (std::abs(sb) < 1 - 1e-9) {
    a = std::atan2(R[3], R[0]);
    c = std::atan2(R[7], R[8]);
  } else {  // gimbal lock: only a ∓ c is determined; take c = 0
    c = 0;
    a = std::atan2(-R[1], R[4]);
  }
  zyx[0] = a * deg;
  zyx[1] = b * deg;
  zyx[2] = c * deg;
}

}  // namespace imutext::smpl

namespace imutext::smpl {

std::vector<float> axis_angles(const Motion& m) {
  std::vector<float> out(static_cast<size_t>(m.frames) * kJoints * 3);
  for (int64_t i = 0; i < m.frames * kJoints; ++i) {
    double aa[3];
    axis_angle(m.local.data() + i * 9, aa);
    for (int k = 0; k < 3; ++k) out[i * 3 + k] = static_cast<float>(aa[k]);
  }
  return out;
}

std::vector<float> positions(const Motion& m) {
  std::vector<float> out(static_cast<size_t>(m.frames) * kJoints * 3);
  for (int64_t t = 0; t < m.frames; ++t) {
    double p[kJoints * 3];
    forward_kinematics(m.global.data() + t * kJoints * 9, m.trans.data() + t * 3, m.offset, p);
    for (int i = 0; i < kJoints * 3; ++i) out[t * kJoints * 3 + i] = static_cast<float>(p[i]);
  }
  return out;
}

}  // namespace imutext::smpl
