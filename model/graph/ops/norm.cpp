// kLayerNorm (kernels/layernorm).
#include "model/graph/ops/ops.h"
#include "model/io/config.h"

namespace imutext::plan::ops {

void layernorm_run(const Op& o, const OpArgs& a) {
  const team::Range s = op_rows(o, a.M, a.tid, a.nt, a.units);
  if (s.empty()) return;
  const size_t at = (a.row0 + s.b) * o.K;
  o.layernorm(a.buf(o.io[LayerNormIo::x]) + at, s.e - s.b, o.K, o.K, o.c[LayerNormC::gamma], o.c[LayerNormC::beta],
              Config::kLayerNormEps, a.buf(o.io[LayerNormIo::y]) + at, o.K);
}

double layernorm_bytes(const Op& o, const Vars& v) { return 4.0 * (o.M.at(v) * o.K + 2 * o.K); }

size_t rows_by_k_unit_floats(const Op& o, int, size_t rows, size_t) { return rows * o.K; }

}  // namespace imutext::plan::ops
