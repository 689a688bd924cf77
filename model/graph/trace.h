#pragma once
// The trace hook both engines call with every named intermediate of SPEC §9.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace imutext {

// Receives every named intermediate of SPEC §9 (name, data, shape) as it is produced.
using TraceFn = std::function<void(const std::string& name, const float* data, std::vector<int64_t> shape)>;

}  // namespace imutext
