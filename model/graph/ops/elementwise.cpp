// Element-wise ops: σ and its sums (kernels/activation), a row mean, a table add,
// QuickGELU in place.
#include <algorithm>

#include "model/graph/ops/ops.h"
#include "model/io/config.h"

namespace imutext::plan::ops {

void sigma_run(const Op& o, const OpArgs& a) {
  constexpr int F = Config::imu_floats(), S = Config::kSensors, J = Config::kSensorChannels;
  const team::Range s = op_rows(o, a.M, a.tid, a.nt);
  float* u = a.buf(o.io[SigmaIo::u]);
  for (int t = s.b; t < s.e; ++t) {
    float* sg = a.buf(o.io[SigmaIo::sigma]) + t * F;
    o.activation->softplus_floor(sg, F, o.f);
    for (int k = 0; k < S; ++k) {
      float acc = 0.f;
      for (int j = 0; j < J; ++j) acc += sg[k * J + j];
      u[t * S + k] = acc;
    }
  }
}
size_t sigma_unit_floats(const Op& o, int buf, size_t, size_t g) {
  return g * (buf == o.io[SigmaIo::sigma] ? Config::imu_floats() : Config::kSensors);
}

void mean_rows_run(const Op& o, const OpArgs& a) {
  if (a.tid != 0) return;
  const int C = o.K, M = a.M;
  const float* x = a.buf(o.io[MeanIo::x]);
  float* mean = a.buf(o.io[MeanIo::mean]);
  // t outer, so the adds run along rows (vectorised); each column's sum keeps its order
  std::fill_n(mean, C, 0.f);
  for (int t = 0; t < M; ++t)
    for (int i = 0; i < C; ++i) mean[i] += x[t * C + i];
  for (int i = 0; i < C; ++i) mean[i] /= M;
}

void add_table_run(const Op& o, const OpArgs& a) {
  const team::Range s = op_rows(o, a.M, a.tid, a.nt);
  float* x = a.buf(o.io[AddTableIo::x]);
  const float* table = o.c[AddTableC::table];
  for (size_t i = static_cast<size_t>(s.b) * o.K; i < static_cast<size_t>(s.e) * o.K; ++i) x[i] += table[i];
}

void quick_gelu_run(const Op& o, const OpArgs& a) {
  const team::Range s = op_rows(o, a.M, a.tid, a.nt);
  if (!s.empty())
    o.activation->quick_gelu(a.buf(o.io[QuickGeluIo::x]) + static_cast<size_t>(s.b) * o.N, (s.e - s.b) * o.N);
}

}  // namespace imutext::plan::ops
