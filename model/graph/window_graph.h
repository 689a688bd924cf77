#pragma once
// The window graph (SPEC §3–§7) as a plan: model/graph/window_graph.cpp.
#include "model/graph/plan.h"

namespace imutext {

// The plan's external buffers, bound per run by the Session, and its per-frame section:
// ops [0, sensor_ops) are the sensor encoder (SPEC §3, rows per Var::kFrames), leaving
// sensor.out [T, C] in `sensor_out` and σ [T, 72] in `sigma` for the ops after them.
struct WindowBuffers {
  int imu = -1, clip = -1, head = -1, sigma_out = -1, rotmat = -1;
  // Offline models: the labels' times (float [n]) and groups (int32 [n]), and sim (float [1]).
  int label_time = -1, label_group = -1, sim = -1;
  int sensor_out = -1, sigma = -1;
  size_t sensor_ops = 0;
  // Offline models: ops [text_begin, text_end) are the text encoder (SPEC §5 steps 2–3),
  // from the labels' CLIP features, times and groups alone to M in `text_out`, which no
  // op after them writes: a window whose text inputs equal the previous window's may
  // skip them (Session, SessionOptions::reuse_text).
  size_t text_begin = 0, text_end = 0;
  int text_out = -1;
};

// Adds every op of one window for `cfg` to `g`, in SPEC order.
void build_window_graph(plan::Builder& g, const Config& cfg, WindowBuffers& b);

}  // namespace imutext
