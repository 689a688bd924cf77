#pragma once
// The plain engine: SPEC §3–§7 for one T-frame window, composed from the scalar
// reference kernels. It allocates freely and is written to be read next to the
// SPEC; it is the baseline and the oracle the optimised graph is tested against.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "model/graph/window.h"
#include "model/io/params.h"

namespace imutext {

// imu: [T, 6, 12] normalised (SPEC §1). labels: required for offline models, ignored
// (must be null) for online ones. Throws Error on bad labels (count, group, tokens
// without EOT, token id outside the vocabulary).
WindowOutputs run_window_plain(const Model& model, const float* imu, const WindowLabels* labels,
                               const TraceFn& trace = {});

// The frozen CLIP tower of SPEC §5.1 for one label: tokens [context] → [width].
// Only positions up to the first EOT are computed: the causal mask makes the rest
// irrelevant to the EOT feature.
std::vector<float> clip_feature_plain(const Model& model, const int32_t* tokens);

}  // namespace imutext
