// kLinear: a GEMM split across the team (kernels/gemm).
#include <algorithm>

#include "model/graph/ops/ops.h"

namespace imutext::plan::ops {

namespace {
// By rows when there are enough of them (every thread streams the whole panel set from
// L2), else by whole output panels.
void team_linear(const Op& o, const float* x, int M, float* y, int tid, int nt, int units) {
  const PackedGemm& w = o.w;
  if (M <= 0) return;
  if (nt == 1) return o.gemm(w, x, M, o.ldx, y, o.ldy, o.epilogue, 0, w.N);
  if (M >= gemm_row_split(w.type) || o.frames) {  // by-frames GEMMs always split by rows (derive_frames)
    const team::Range r = op_rows(o, M, tid, nt, units);
    if (!r.empty())
      o.gemm(w, x + static_cast<size_t>(r.b) * o.ldx, r.e - r.b, o.ldx, y + static_cast<size_t>(r.b) * o.ldy, o.ldy,
             o.epilogue, 0, w.N);
    return;
  }
  const int panels = (w.N + w.nr - 1) / w.nr;
  const team::Range p = team::share(panels, tid, nt);
  if (!p.empty()) o.gemm(w, x, M, o.ldx, y, o.ldy, o.epilogue, p.b * w.nr, std::min(p.e * w.nr, w.N));
}
}  // namespace

void linear_run(const Op& o, const OpArgs& a) {
  team_linear(o, a.buf(o.io[LinearIo::x]) + o.x_off + a.row0 * o.ldx, a.M,
              a.buf(o.io[LinearIo::y]) + o.y_off + a.row0 * o.ldy, a.tid, a.nt, a.units);
}

double linear_flops(const Op& o, const Vars& v) { return 2.0 * o.M.at(v) * o.N * o.K; }

double linear_bytes(const Op& o, const Vars& v) {
  const double m = o.M.at(v);
  return o.weight_bytes() + 4.0 * (m * o.K + (o.epilogue == Epilogue::kBiasResidual ? m * o.N : 0));
}

size_t linear_unit_floats(const Op& o, int buf, size_t rows, size_t) {
  return rows * static_cast<size_t>(buf == o.io[LinearIo::x] ? o.ldx : o.ldy);
}

}  // namespace imutext::plan::ops
