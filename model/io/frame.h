#pragma once
// Reading validation at every entry point (Stream::push, run_stream, recordings, the CLI,
// the C API): one raw or normalised frame [6, 12] per SPEC §1.
#include <cstdint>

namespace imutext {

// Reading validation at every entry point (Stream::push, run_stream, the CLI, the C API).
// A rotation is accepted when every entry of RᵀR − I is within kRotationTolerance in
// absolute value and det R > 0.
constexpr float kRotationTolerance = 1e-2f;
// One row-major rotation: worst = max|RᵀR − I| (entry-wise), det = det R; true when
// worst <= kRotationTolerance and det > 0.
bool rotation_ok(const float* R, double& worst, double& det);
// Checks one frame [6, 12] (acceleration 3, row-major R 9 per sensor): finite values,
// orthonormal rotations. Throws Error "<what> frame <f>, sensor <s> (<name>): ...".
void check_frame(const float* frame, int64_t frame_index, const char* what = "imu");

}  // namespace imutext
