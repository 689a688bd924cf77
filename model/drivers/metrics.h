#pragma once
// Pose accuracy of reconstructed motion against ground truth, as TransPose's evaluation
// (the paper's §4.1 metrics), on SPEC §7 outputs (rotations in the pelvis frame,
// positions relative to the pelvis):
//   SIP error     mean angle (deg) of R_predᵀ R_true over the hips and shoulders (SMPL 1,
//                 2, 16, 17), per frame, then over frames
//   angular error the same over all regressed joints (15)
//   position      mean ‖p_pred − p_true‖ (cm) over the regressed joints, root-aligned
//   jitter        mean ‖(p(t) − 3p(t−1) + 3p(t−2) − p(t−3))·60³‖ (m/s³) of the predicted
//                 joint positions in world orientation, R_root(t)·p(t) (root at the
//                 origin, as TransPose), over the joints and the frames t with three
//                 predecessors in the evaluated range
// Angles of R_predᵀ R_true lie in [0°, 180°]: atan2 of the rotation's sine and cosine
// (both from the matrix), so small errors keep their precision.
#include <cstdint>
#include <string>
#include <vector>

namespace imutext {

// The rotation angle (radians) of Aᵀ B for row-major 3 × 3 rotations A, B.
double relative_angle(const float* A, const float* B);

struct PoseMetrics {
  int64_t frames = 0;         // frames in the SIP / angle / position means
  int64_t jitter_frames = 0;  // frames in the jitter means (those with 3 predecessors)
  double sip_deg = 0, ang_deg = 0, pos_cm = 0;
  double jitter = 0;       // of the prediction, m/s³
  double jitter_true = 0;  // of the ground truth, the same definition
};

// Inputs, per frame t of L: rotations [L, J, 3, 3] and positions [L, J, 3] predicted and
// true, R_root [L, 3, 3] (world, row-major: the pelvis sensor after calibration),
// kind [L] in [0, kinds). `joints`: the SMPL index of each of the J joints. Frames before
// `first` are left out (e.g. a calibration T-pose). Returns one PoseMetrics per kind
// (frames of that kind; jitter at frame t counts for kind[t]) and, last, all frames.
std::vector<PoseMetrics> pose_metrics(int64_t L, const std::vector<int>& joints, const float* rot_pred,
                                      const float* rot_true, const float* pos_pred, const float* pos_true,
                                      const float* root_rot, const int32_t* kind, int kinds, int64_t first = 0);

}  // namespace imutext
