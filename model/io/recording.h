#pragma once
// Sensor recordings as live-capture tools export them: a CSV of raw readings, one row
// per frame and sensor (docs/recordings.md). The header names the columns, in any
// order; columns it does not need (timestamps, status) are ignored:
//   frame, sensor                  frame index (consecutive integers) and sensor: 0..5 or
//                                  pelvis|root, left_lower_leg, right_lower_leg,
//                                  left_wrist, right_wrist, head
//   qw, qx, qy, qz                 the device orientation (sensor → global) as a unit
//     or r00, r01, …, r22          quaternion (Hamilton, w first), or a row-major matrix
//   ax, ay, az                     acceleration, gravity removed; its unit (g or m/s²)
//                                  and frame (global or sensor) are the reader's options
// Names match in any case; a UTF-8 byte order mark is skipped; lines end in \n, \r\n or
// \r. Lines that are empty or start with '#' are skipped. Each frame has each sensor once,
// its rows together. A row with a missing field, a value that is not a finite number, a
// value beyond float range, a quaternion whose norm is not 1 within 1e-2 (it is then
// normalised) or a matrix that is not a rotation (max|RᵀR − I| ≤ 1e-2, det > 0) is refused: Error
// "<file> line L, column C (name): …".
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace imutext {

struct Recording {
  int64_t frames = 0;
  int64_t first_frame = 0;  // the frame index of the first row
  // [frames, 6, 12] per sensor: acceleration as recorded (3), then the sensor-to-global
  // rotation R_IS (9, row-major): the raw readings Calibration takes.
  std::vector<float> raw;
};

Recording read_recording_csv(const std::string& path);
// The same in bounded memory: the file is read in blocks and every frame [6][12] goes
// to on_frame as soon as it is complete (an error may come after some frames went);
// returns the frame count, *first_frame (optional) the first row's frame index.
int64_t stream_recording_csv(const std::string& path, const std::function<void(const float*)>& on_frame,
                             int64_t* first_frame = nullptr);
// The same on the file's text; `source` names it in errors.
Recording parse_recording_csv(std::string_view text, const std::string& source);

}  // namespace imutext
