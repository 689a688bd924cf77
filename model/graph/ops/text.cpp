// The text side's inputs: §5 text rows, §6 fusion text rows with sim, and CLIP's
// embedding and EOT gather (§5.1).
#include <algorithm>
#include <cmath>

#include "model/graph/ops/ops.h"
#include "model/graph/preprocess.h"

namespace imutext::plan::ops {

void text_input_run(const Op& o, const OpArgs& a) {
  const float* time = a.buf(o.io[TextInputIo::time]);
  const int32_t* group = a.ints(o.io[TextInputIo::group]);
  const int w = o.K;
  const team::Range s = op_rows(o, a.M, a.tid, a.nt);
  const float* clip = a.buf(o.io[TextInputIo::clip]);
  for (int i = s.b; i < s.e; ++i) {
    float* row = a.buf(o.io[TextInputIo::out]) + static_cast<size_t>(i) * w;
    if (i == 0) {
      std::copy_n(o.c[TextInputC::cls], w, row);
      continue;
    }
    const float* g = o.c[TextInputC::group] + group[i - 1] * w;
    std::copy_n(clip + static_cast<size_t>(i - 1) * w, w, row);
    sinusoid(time[i - 1], w, row, true, o.divisors.data());
    for (int d = 0; d < w; ++d) row[d] += g[d];
  }
}

void fusion_text_run(const Op& o, const OpArgs& a) {
  const int C = o.K;
  const team::Range s = op_rows(o, a.M, a.tid, a.nt);
  const float* cls = a.buf(o.io[FusionTextIo::cls]);
  const float* time = a.buf(o.io[FusionTextIo::time]);
  float* m = a.buf(o.io[FusionTextIo::out]);
  std::copy_n(a.buf(o.io[FusionTextIo::text]) + static_cast<size_t>(s.b) * C, static_cast<size_t>(s.e - s.b) * C,
              m + static_cast<size_t>(s.b) * C);
  for (int i = s.b; i < s.e; ++i) {
    float* row = m + static_cast<size_t>(i) * C;
    if (i == 0) {  // before M_0 gets its group
      double ab = 0, aa = 0, bb = 0;
      for (int d = 0; d < C; ++d)
        ab += double(cls[d]) * row[d], aa += double(cls[d]) * cls[d], bb += double(row[d]) * row[d];
      *a.buf(o.io[FusionTextIo::sim]) = static_cast<float>(ab / std::sqrt(std::max(aa * bb, 1e-16)));
    }
    for (int d = 0; d < C; ++d) row[d] += o.c[FusionTextC::group][d];
    if (i >= 1) sinusoid(time[i - 1], C, row, true, o.divisors.data());
  }
}

void clip_embed_run(const Op& o, const OpArgs& a) {
  const int w = o.K, context = o.N;
  const int32_t* tokens = a.ints(o.io[ClipEmbedIo::tokens]);
  const int32_t *len = a.ints(o.io[ClipEmbedIo::lengths]), *off = a.ints(o.io[ClipEmbedIo::offsets]);
  for (int i = a.tid; i < a.r.vars[static_cast<int>(Var::kLabels)]; i += a.nt)
    for (int j = 0; j < len[i]; ++j) {
      const float* e = o.c[ClipEmbedC::token] + static_cast<size_t>(tokens[static_cast<size_t>(i) * context + j]) * w;
      float* row = a.buf(o.io[ClipEmbedIo::x]) + static_cast<size_t>(off[i] + j) * w;
      for (int d = 0; d < w; ++d) row[d] = e[d] + o.c[ClipEmbedC::position][j * w + d];
    }
}

void clip_gather_run(const Op& o, const OpArgs& a) {
  const int w = o.K;
  const int32_t *len = a.ints(o.io[ClipGatherIo::lengths]), *off = a.ints(o.io[ClipGatherIo::offsets]);
  for (int i = a.tid; i < a.r.vars[static_cast<int>(Var::kLabels)]; i += a.nt)
    std::copy_n(a.buf(o.io[ClipGatherIo::x]) + static_cast<size_t>(off[i] + len[i] - 1) * w, w,
                a.buf(o.io[ClipGatherIo::features]) + static_cast<size_t>(i) * w);
}

}  // namespace imutext::plan::ops
