// kPoseOutput: σ out and 6D → rotation matrices (kernels/pose), SPEC §7.
#include <algorithm>

#include "model/graph/ops/ops.h"
#include "model/io/config.h"

namespace imutext::plan::ops {

void pose_output_run(const Op& o, const OpArgs& a) {
  const team::Range s = op_rows(o, a.M, a.tid, a.nt, a.units);
  const int Y = o.K, J = o.N;
  constexpr int F = Config::sigma_floats();
  for (int t = static_cast<int>(a.row0) + s.b; t < static_cast<int>(a.row0) + s.e; ++t) {
    std::copy_n(a.buf(o.io[PoseIo::sigma]) + t * F, F, a.buf(o.io[PoseIo::sigma_out]) + t * F);
    o.pose->rot6d(a.buf(o.io[PoseIo::head]) + t * Y, J, a.buf(o.io[PoseIo::rotmat]) + static_cast<size_t>(t) * J * 9);
  }
}

size_t pose_unit_floats(const Op& o, int buf, size_t, size_t g) {
  return g * (buf == o.io[PoseIo::head] ? o.K : buf == o.io[PoseIo::rotmat] ? o.N * 9 : Config::imu_floats());
}

}  // namespace imutext::plan::ops
