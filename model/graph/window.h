#pragma once
// What a window is, for both engines (the plain reference and the planned graph):
// its text input, its outputs (SPEC §7, names as SPEC §9), the trace hook, and the
// checks both engines run before and after a window.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "model/graph/trace.h"
#include "model/io/config.h"

namespace imutext {

// Text input of an offline window: n labels, each with CLIP features given directly
// (from a label bank, [n, width]) or as token ids ([n, context], run through the
// frozen CLIP tower).
struct WindowLabels {
  int n = 0;
  std::vector<int32_t> tokens;  // [n, context], or empty when `clip` is given
  std::vector<float> clip;      // [n, width], or empty
  std::vector<int32_t> group;   // [n], 0 = sequence label, 1 = frame label
  std::vector<float> time;      // [n], window-local frame index
};

// The outputs of SPEC §7 for one window (names as SPEC §9).
struct WindowOutputs {
  std::vector<float> sigma;     // [T, 72]
  std::vector<float> head_out;  // [T, 138]: rot6d | pos | root_vel per frame
  std::vector<float> rotmat;    // [T, 15, 3, 3]
  bool has_sim = false;
  float sim = 0.f;
};

// Throws Error("<source>: window frame F, sensor S (<name>): acceleration|rotation
// value J is not finite") on the first NaN or ±Inf of imu [frames, 72]. Both engines
// call it first: one bad reading would make every output it reaches NaN.
void check_window_finite(const float* imu, int frames, const std::string& source);

// Everything both engines check before a window: check_window_finite, labels present
// exactly for offline models, and for labels: count ≤ max_labels, one group (0 or 1)
// and one finite time per label, tokens or CLIP features of the configured shape.
// Allocates only to build an error message.
void check_window_inputs(const Config& cfg, const float* imu, const WindowLabels* labels, const std::string& source);

// After a window: every output finite, else Error naming the output, frame and value
// ("<source>: output 'rotmat' frame 12 value 40 is NaN"). Finite inputs can still
// overflow with extreme weights; a NaN pose must not reach the caller silently. Both
// engines call it (a scan of T·345 floats: ≈0.1 % of a base window).
// Frames [first, first + count) of the outputs (count < 0: all of them).
void check_window_outputs(const Config& cfg, const WindowOutputs& out, const std::string& source, int first = 0,
                          int count = -1);

}  // namespace imutext
