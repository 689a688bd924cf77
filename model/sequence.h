#pragma once
// Sequences of any length (SPEC §8). The window runner is a parameter, so the same
// drivers serve the plain engine and the optimised session.
#include <cstdint>
#include <functional>
#include <vector>

#include "model/plain_graph.h"

namespace imutext {

// Runs one normalised T-frame window ([T, 6, 12]) and returns its outputs.
using WindowRunner = std::function<WindowOutputs(const float* imu)>;

// Per-frame outputs of a sequence of L frames.
struct SequenceOutputs {
  int64_t frames = 0;
  int64_t windows = 0;           // graph runs
  std::vector<float> sigma;      // [L, 72]
  std::vector<float> head_out;   // [L, 138]
  std::vector<float> rotmat;     // [L, 15, 3, 3]
  std::vector<double> window_ms; // wall time of each graph run
};

// SPEC §8 online streaming over a whole recorded sequence: imu [L, 6, 12] normalised
// readings (SPEC §1 is per frame, so normalising first is the same). Every n that is a multiple of
// stream_hop runs frames [n−T, n) (negative indices repeat frame 0) and emits window
// positions stream_emit … stream_emit+hop−1; at the end, copies of the last frame are
// appended until every real frame is emitted exactly once.
SequenceOutputs run_stream(const Config& cfg, const float* imu, int64_t L,
                           const WindowRunner& run);

}  // namespace imutext
