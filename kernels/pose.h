#pragma once
// Head post-processing (SPEC §7): 6D rotation → matrix, and the offline moving average.
namespace imutext {

// r: 6 floats, R: 3×3 row-major with columns b1 b2 b3 (Gram–Schmidt, normalize divides
// by max(‖v‖, 1e-12) as F.normalize).
void rot6d_to_rotmat_ref(const float* r, float* R);

// Centred moving average over time of `channels` channels: frame t averages the frames
// that exist in [t − window/2, t + window/2] (fewer at the ends). x, y: [T, channels],
// must not alias.
void smooth_ref(const float* x, int T, int channels, int window, float* y);

}  // namespace imutext
