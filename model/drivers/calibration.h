#pragma once
// Sensor calibration for real suits (docs/recordings.md has the formulas): world
// alignment, T-pose device-to-bone offsets and acceleration offsets, then the per-frame
// conversion raw sensor reading → body-frame (a, R) → SPEC §1 normalisation.
//
// Frames: I is a sensor's own world ("inertial") frame, S the device frame, B the bone
// the device is strapped to, W the body world frame of the model (SPEC §7: SMPL's own,
// right-handed, y up, the T-pose facing +z with the body's left at +x). A recording's
// world I enters W only through R_WI (a vendor's z-up ENU or NWU world: vendor_world).
// A device reports R_IS (S → I) and an acceleration, gravity removed, either in I
// ("free acceleration", AccelFrame::World) or in S (AccelFrame::Device), in m/s² or in
// g (AccelUnit::G, × 9.80665). All six devices share one I (same vendor, same fusion).
//
//   world alignment     R_WI = R_WS* · R_ISᵀ      (one reading R_IS of a device held at a
//                                                  known orientation R_WS* in W)
//   T-pose offsets      R_SB[s] = (R_WI · R̄_IS[s])ᵀ · R_WB*[s]   (R̄: mean over the T-pose
//                                                  frames, re-orthonormalised by SVD;
//                                                  R_WB*: bone orientations of the T-pose,
//                                                  identity for SMPL)
//   acceleration offset b[s] = mean over the T-pose frames of a_W[s] (the body is still)
//   per frame           R_WB[s] = R_WI · R_IS[s] · R_SB[s]
//                       a_W[s]  = k · R_WI · a_I[s] − b[s]      (World)
//                       a_W[s]  = k · R_WI · R_IS[s] · a_S[s] − b[s]   (Device)
//                       k = 1 (m/s²) or 9.80665 (g)
// then (a_W, R_WB) is the raw frame of SPEC §1 and normalize_imu() gives the model input.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace imutext {

enum class AccelUnit { MetersPerSecond2, G };
enum class AccelFrame { World, Device };

struct CalibrationOptions {
  AccelUnit unit = AccelUnit::MetersPerSecond2;
  AccelFrame frame = AccelFrame::World;
};

constexpr double kStandardGravity = 9.80665;

class Calibration {
 public:
  using Mat3 = std::array<double, 9>;  // row-major
  using Vec3 = std::array<double, 3>;

  explicit Calibration(CalibrationOptions opt = {});

  // Step 1. R_is: the device's reading [9] (row-major, S → I); R_ws_known: its known
  // orientation in W [9]. Both validated (orthonormal within kRotationTolerance).
  void align_world(const float* R_is, const float* R_ws_known);
  // Steps 2 and 3 from n ≥ 1 still T-pose frames of raw readings [n][6][12] (the layout of
  // SPEC §1: acceleration 3, R_IS 9 per device, in sensor order). bone_tpose [6][9]: the
  // bones' T-pose orientations in W, or null for identity. Needs align_world() first.
  void calibrate_tpose(const float* frames, int64_t n, const float* bone_tpose = nullptr);
  // Instead of calibrate_tpose(): each device taken as aligned with its bone (R_SB = I)
  // and no acceleration offset, so to_body() only converts unit and frame.
  void skip_tpose();
  bool ready() const { return aligned_ && tposed_; }

  // Raw reading [6][12] → body frame [6][12] (a_W in m/s², R_WB row-major), SPEC §1's raw
  // input. Validates the reading (check_frame); needs ready().
  void to_body(const float* raw, float* body, int64_t frame_index = 0) const;
  // to_body then SPEC §1 normalisation with acc_scale: the model input [6][12].
  void to_model(const float* raw, float acc_scale, float* out, int64_t frame_index = 0) const;

  const Mat3& world_alignment() const { return R_wi_; }
  const Mat3& bone_offset(int s) const { return R_sb_[s]; }
  const Vec3& acc_offset(int s) const { return b_[s]; }

 private:
  void body_acc_rot(const float* x, int s, double a[3], double R[9], bool with_offset) const;
  CalibrationOptions opt_;
  Mat3 R_wi_{1, 0, 0, 0, 1, 0, 0, 0, 1};
  std::array<Mat3, 6> R_sb_{};
  std::array<Vec3, 6> b_{};
  bool aligned_ = false, tposed_ = false;
};

// The world alignment R_WI (row-major) of a vendor's world frame I: `world` names its
// axes, "w" (I is W already), "enu" (x east, y north, z up), "nwu" (x north, y west,
// z up) or "ned" (x north, y east, z down); facing_deg is the direction the subject
// faces in the T-pose, in degrees about the up axis counterclockwise seen from above,
// from I's x axis (from +z for "w"). R_WI takes that direction to +z and up to +y, so
// the T-pose is SPEC §7's. (The facing cannot come from the readings: a device's
// mounting on its bone is unknown until the T-pose, so any heading fits them.) Throws
// Error naming an unknown world or a facing that is not finite.
std::array<float, 9> vendor_world(const std::string& world, double facing_deg);
extern const char* const kVendorWorlds;  // "w, enu, nwu, ned" for messages

// A whole recording of raw readings [L, 6, 12] (acceleration as recorded, R_IS; e.g.
// read_recording_csv) → SPEC §1's raw input [L, 6, 12] (a_W in m/s², R_WB): world
// alignment R_wi (row-major; null: identity, the devices' global frame is the model's
// world frame), then with tpose_frames ≥ 1 the T-pose offsets and acceleration offsets
// from frames [0, tpose_frames) (the subject still in the T-pose, bones at identity),
// or with 0 skip_tpose(). Every frame is converted, the T-pose ones too. What `imutext
// run --calibrate-tpose` and the C API call; `used` (optional) receives the calibration.
std::vector<float> calibrate_recording(const float* raw, int64_t L, CalibrationOptions opt, int64_t tpose_frames,
                                       const float* R_wi = nullptr, Calibration* used = nullptr);

}  // namespace imutext
