#pragma once
// A 24-joint SMPL pose from the model's outputs (SPEC §7 "What the outputs mean", the
// way TransPose builds it): the pelvis (joint 0) takes the pelvis sensor's rotation,
// each regressed joint j its global rotation R_root · rotmat_j, every other joint is
// identity relative to its parent; local rotations are then G_parent^T · G_j down the
// SMPL tree. Translation integrates root_vel from a start p(0):
// p(t+1) = p(t) + R_root(t) · root_vel(t) / 60. Everything is in SPEC §7's world W
// (right-handed, y up, the rest T-pose facing +z), which is also BVH's and SMPL's
// convention: an export needs no axis change.
#include <array>
#include <cstdint>
#include <vector>

#include "model/io/config.h"

namespace imutext::smpl {

constexpr int kJoints = 24;
constexpr double kFps = 60.0;
extern const std::array<int, kJoints> kParent;        // -1 for the pelvis
extern const std::array<const char*, kJoints> kName;  // "Pelvis", "L_Hip", …
// Rest pose of the SMPL neutral mean body (the J_regressor on v_template), each joint
// relative to its parent, metres, y up, facing +z; the pelvis's entry is 0.
using Skeleton = std::array<std::array<double, 3>, kJoints>;
extern const Skeleton kOffset;
// The pelvis height above the floor in the rest pose: minus the lowest joint's height.
double rest_height(const Skeleton& offset);

struct Motion {
  int64_t frames = 0;
  Skeleton offset = kOffset;   // the skeleton the positions and the BVH hierarchy use
  std::vector<double> local;   // [L, 24, 9] row-major; joint 0: the pelvis's global rotation
  std::vector<double> global;  // [L, 24, 9] world rotations
  std::vector<double> trans;   // [L, 3] pelvis position, metres (p(0) = 0)
};

// rotmat [L, J, 3, 3] (R_root^T R_j of the J joints of cfg.joints, row-major), root
// [L, 3, 3] (the pelvis sensor's R_root, i.e. the normalised input's root rotation),
// root_vel [L, 3]; skeleton: the rest offsets (default SMPL's mean body); start [3]:
// p(0), or null for the pelvis at rest_height(skeleton) above x = z = 0 (the feet on
// the floor y = 0 in the rest pose). Throws Error when cfg.joints names a joint
// outside 1..23 or an input is not finite or not a rotation.
Motion build_motion(const Config& cfg, const float* rotmat, const float* root, const float* root_vel, int64_t L,
                    const Skeleton& skeleton = kOffset, const double* start = nullptr);

// World positions [24, 3] of one frame: p_0 = trans, p_j = p_parent + G_parent · offset_j.
void forward_kinematics(const double* global, const double* trans, const Skeleton& offset, double* pos);
// Rotation matrix (row-major) → axis-angle (axis · angle, angle in [0, π]).
void axis_angle(const double* R, double* aa);
// Rotation matrix → BVH Euler angles in degrees for the channel order
// "Zrotation Yrotation Xrotation", i.e. R = Rz(z) · Ry(y) · Rx(x); out = {z, y, x}.
void euler_zyx_degrees(const double* R, double* zyx);

}  // namespace imutext::smpl

namespace imutext::smpl {
// Per frame and joint: the local rotations as axis-angle [L, 24, 3] (SMPL's pose
// parameters; joint 0 = global orientation), and the world joint positions [L, 24, 3]
// by forward_kinematics.
std::vector<float> axis_angles(const Motion& m);
std::vector<float> positions(const Motion& m);
}  // namespace imutext::smpl
