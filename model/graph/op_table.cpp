// The op table: one row per OpCode, in enum order (checked at compile time).
#include <algorithm>
#include <array>

#include "model/graph/op.h"
#include "model/graph/ops/ops.h"
#include "model/io/config.h"

namespace imutext::plan {

namespace {
using namespace ops;
struct Row {
  OpCode code;
  OpInfo info;
};
// code: name, kind, split, row-local, tail, run, flops, bytes, unit floats
constexpr Row kRows[] = {
    {OpCode::kLinear,
     {"linear", OpKind::kGemm, Split::kGemm, true, true, linear_run, linear_flops, linear_bytes, linear_unit_floats}},
    {OpCode::kLayerNorm,
     {"layernorm", OpKind::kNorm, Split::kRows, true, true, layernorm_run, nullptr, layernorm_bytes,
      rows_by_k_unit_floats}},
    {OpCode::kUgsaAttention,
     {"ugsa", OpKind::kAttention, Split::kRows, true, false, ugsa_run, ugsa_flops, qkv_bytes, ugsa_unit_floats}},
    {OpCode::kWindowAttention,
     {"window-attention", OpKind::kAttention, Split::kItems, true, false, window_attention_run, window_attention_flops,
      window_attention_bytes, nullptr}},
    // every query row reads every key row
    {OpCode::kSelfAttention,
     {"self-attention", OpKind::kAttention, Split::kRows, false, false, self_attention_run, keys_attention_flops,
      qkv_bytes, nullptr}},
    // every query row reads every text row
    {OpCode::kCrossAttention,
     {"cross-attention", OpKind::kAttention, Split::kRows, false, false, cross_attention_run, keys_attention_flops,
      cross_attention_bytes, nullptr}},
    {OpCode::kSensorSigma,
     {"sensor-sigma", OpKind::kElementwise, Split::kRows, true, false, sigma_run, nullptr, nullptr, sigma_unit_floats}},
    {OpCode::kMeanRows,
     {"mean-rows", OpKind::kElementwise, Split::kThread0, true, false, mean_rows_run, nullptr, nullptr, nullptr}},
    {OpCode::kTextInput,
     {"text-input", OpKind::kElementwise, Split::kRows, true, false, text_input_run, nullptr, nullptr, nullptr}},
    // row 0's thread reads all of F_cls
    {OpCode::kFusionText,
     {"fusion-text", OpKind::kElementwise, Split::kRows, false, false, fusion_text_run, nullptr, nullptr, nullptr}},
    {OpCode::kAddTable,
     {"add-table", OpKind::kElementwise, Split::kRows, true, false, add_table_run, nullptr, nullptr,
      rows_by_k_unit_floats}},
    {OpCode::kPoseOutput,
     {"pose-output", OpKind::kElementwise, Split::kRows, true, true, pose_output_run, nullptr, nullptr,
      pose_unit_floats}},
    {OpCode::kClipEmbed,
     {"clip-embed", OpKind::kElementwise, Split::kLabels, true, false, clip_embed_run, nullptr, nullptr, nullptr}},
    {OpCode::kClipAttention,
     {"clip-attention", OpKind::kAttention, Split::kLabels, true, false, clip_attention_run, nullptr, nullptr,
      nullptr}},
    {OpCode::kQuickGelu,
     {"quick-gelu", OpKind::kElementwise, Split::kRows, true, false, quick_gelu_run, nullptr, nullptr, nullptr}},
    {OpCode::kClipGather,
     {"clip-gather", OpKind::kElementwise, Split::kLabels, true, false, clip_gather_run, nullptr, nullptr, nullptr}},
};
constexpr bool in_order() {
  if (std::size(kRows) != static_cast<size_t>(OpCode::kCount)) return false;
  for (size_t i = 0; i < std::size(kRows); ++i)
    if (static_cast<size_t>(kRows[i].code) != i) return false;
  return true;
}
static_assert(in_order(), "kRows: one row per OpCode, in enum order");
}  // namespace

const OpInfo& op_info(OpCode code) { return kRows[static_cast<size_t>(code)].info; }

const char* op_kind_name(OpKind k) {
  constexpr const char* names[] = {"gemm", "attention", "layernorm", "element-wise", "barrier wait"};
  return names[static_cast<int>(k)];
}

team::Range op_rows(const Op& o, int M, int tid, int nt, int units) {
  if (!o.frames) return team::share(M, tid, nt);
  if (o.M.var == Var::kFrames) {
    // Per-frame ops run on the run's frame count F, M.per rows each, in units of g
    // frames as every by-frames op (a stream's new frames may end in a short unit).
    const int F = M / o.M.per, g = o.frames / o.units;
    const team::Range u = team::share((F + g - 1) / g, tid, nt);
    return {std::min(u.b * g, F) * o.M.per, std::min(u.e * g, F) * o.M.per};
  }
  const int per = M / units;  // rows per unit
  const team::Range u = team::share(units, tid, nt);
  return {u.b * per, u.e * per};
}

double Op::flops(const Vars& v) const {
  const auto f = op_info(code).flops;
  return f ? f(*this, v) : 0;
}
double Op::bytes_read(const Vars& v) const {
  const auto f = op_info(code).bytes;
  return f ? f(*this, v) : 0;
}
double Op::weight_bytes() const { return code == OpCode::kLinear ? 4.0 * gemm_packed_floats(N, K, w.isa, w.type) : 0; }
bool Op::row_local() const { return op_info(code).row_local; }

size_t Op::unit_floats(int b) const {
  const auto f = op_info(code).unit_floats;
  if (!frames || !f) return 0;
  const size_t g = static_cast<size_t>(frames / units);                                          // frames per unit
  const size_t rows = M.var == Var::kFrames ? M.per * g : static_cast<size_t>(M.fixed / units);  // rows per unit
  return f(*this, b, rows, g);
}

}  // namespace imutext::plan
