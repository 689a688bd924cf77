// The attention ops (kernels/attention): UGSA (§3.4), window (§4, §6), self (§5),
// cross (§6), and CLIP's causal attention per label (§5.1).
#include "model/graph/ops/ops.h"
#include "model/io/config.h"

namespace imutext::plan::ops {

void ugsa_run(const Op& o, const OpArgs& a) {
  const team::Range s = op_rows(o, a.M, a.tid, a.nt);
  o.attention->ugsa(a.buf(o.io[UgsaIo::qkv]), a.buf(o.io[UgsaIo::u]), a.M, o.K, o.heads, a.buf(o.io[UgsaIo::out]), s.b,
                    s.e);
}
double ugsa_flops(const Op& o, const Vars& v) {
  return 2.0 * (2.0 * o.M.at(v) * Config::kSensors * Config::kSensors * o.K);  // sensor pairs per frame
}
double qkv_bytes(const Op& o, const Vars& v) { return 4.0 * 3 * o.M.at(v) * o.K; }
size_t ugsa_unit_floats(const Op& o, int buf, size_t, size_t g) {
  constexpr size_t S = Config::kSensors;
  return g * (buf == o.io[UgsaIo::qkv] ? S * 3 * o.K : buf == o.io[UgsaIo::u] ? S : S * o.K);
}

void window_attention_run(const Op& o, const OpArgs& a) {
  const team::Range s = team::share(o.heads * (a.M / o.window), a.tid, a.nt);
  o.attention->window(a.buf(o.io[AttentionIo::qkv]), a.buf(o.io[AttentionIo::out]), a.M, o.K, o.heads, o.window,
                      o.shift, o.c[WindowC::table], s.b, s.e);
}
double window_attention_flops(const Op& o, const Vars& v) { return 2.0 * (2.0 * o.M.at(v) * o.window * o.K); }
double window_attention_bytes(const Op& o, const Vars& v) {
  const double m = o.M.at(v);
  return 4.0 * (3 * m * o.K + o.heads * m * o.window);
}

void self_attention_run(const Op& o, const OpArgs& a) {
  const team::Range s = op_rows(o, a.M, a.tid, a.nt);
  o.attention->self(a.buf(o.io[AttentionIo::qkv]), a.M, o.K, o.heads, false, nullptr, a.buf(o.io[AttentionIo::out]),
                    s.b, s.e);
}
double keys_attention_flops(const Op& o, const Vars& v) { return 2.0 * (2.0 * o.M.at(v) * o.keys.at(v) * o.K); }

void cross_attention_run(const Op& o, const OpArgs& a) {
  const team::Range s = op_rows(o, a.M, a.tid, a.nt);
  o.attention->cross(a.buf(o.io[AttentionIo::qkv]), a.buf(o.io[AttentionIo::kv]), a.M, o.keys.at(a.r.vars), o.K,
                     o.heads, nullptr, a.buf(o.io[AttentionIo::out]), s.b, s.e);
}
double cross_attention_bytes(const Op& o, const Vars& v) { return 4.0 * (o.M.at(v) * o.K + 2.0 * o.keys.at(v) * o.K); }

void clip_attention_run(const Op& o, const OpArgs& a) {
  const int w = o.K;
  const int32_t *len = a.ints(o.io[ClipAttentionIo::lengths]), *off = a.ints(o.io[ClipAttentionIo::offsets]);
  for (int i = a.tid; i < a.r.vars[static_cast<int>(Var::kLabels)]; i += a.nt)
    o.attention->self(a.buf(o.io[ClipAttentionIo::qkv]) + static_cast<size_t>(off[i]) * 3 * w, len[i], w, o.heads,
                      /*causal=*/true, nullptr, a.buf(o.io[ClipAttentionIo::out]) + static_cast<size_t>(off[i]) * w, 0,
                      len[i]);
}

}  // namespace imutext::plan::ops
