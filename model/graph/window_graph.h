#pragma once
// The window graph (SPEC §3–§7) as a plan: model/graph/window_graph.cpp.
#include "model/graph/plan.h"

namespace imutext {

// The plan's external buffers, bound per run by the Session.
struct WindowBuffers {
  int imu = -1, clip = -1, head = -1, sigma_out = -1, rotmat = -1;
};

// Adds every op of one window for `cfg` to `g`, in SPEC order.
void build_window_graph(plan::Builder& g, const Config& cfg, WindowBuffers& b);

}  // namespace imutext
