#include "model/graph/clip.h"

#include <string>

#include "model/graph/ops/ops.h"

namespace imutext {
namespace {

using plan::Builder;
using plan::Dim;
using plan::OpCode;
using plan::Var;

// SPEC §5.1, one builder call per op. Rows are the live positions of all labels
// (Var::kClipRows); the per-label ops run label i on thread i mod nt.
struct ClipExternals {
  int tokens = -1, lengths = -1, offsets = -1, features = -1;
};

void build_clip_graph(Builder& g, const Config& cfg, ClipExternals& b) {
  const TextConfig& tc = *cfg.text;
  const int w = tc.width;
  const Dim rows(Var::kClipRows);
  const size_t R = static_cast<size_t>(cfg.max_labels) * tc.context;  // worst case: every position live
  b.tokens = g.external("tokens"), b.lengths = g.external("lengths"), b.offsets = g.external("offsets");
  b.features = g.external("features");
  const int features = b.features;
  const int x = g.buffer("x", R * w), n = g.buffer("n", R * w), qkv = g.buffer("qkv", R * 3 * w);
  const int att = g.buffer("att", R * w), hid = g.buffer("hid", R * 4 * w);
  // Embedding of the live positions: token_embedding[id] + positional_embedding[j].
  using namespace plan::ops;
  plan::Op& e = g.op(OpCode::kClipEmbed, {b.tokens, b.lengths, b.offsets}, {x});
  e.label = "text.clip.embedding";
  e.io[ClipEmbedIo::tokens] = b.tokens, e.io[ClipEmbedIo::lengths] = b.lengths;
  e.io[ClipEmbedIo::offsets] = b.offsets, e.io[ClipEmbedIo::x] = x, e.K = w, e.N = tc.context;
  // The token table stays in the weights (a view into the mapped file, SafeTensors:
  // vocab × width, 101 MB in base): a run reads only its labels' rows, so only their
  // pages are resident, where a packed copy would keep all of it. The one op pointer
  // not into the packed buffer (tests/model/graph/test_memory.cpp checks that it is the only one).
  e.c[plan::ops::ClipEmbedC::token] = g.param("text.clip.token_embedding.weight");
  e.c[plan::ops::ClipEmbedC::position] = g.constant("text.clip.positional_embedding");
  for (int l = 0; l < tc.clip_layers; ++l) {
    const std::string pre = "text.clip.transformer.resblocks." + std::to_string(l);
    // x += out_proj(causal MHA(ln_1(x))), heads split per label.
    g.layernorm(pre + ".ln_1", x, n, rows, w);
    g.linear(pre + ".attn.in_proj", n, qkv, rows, w, 3 * w, Epilogue::kBias, true, pre + ".attn.in_proj_weight",
             pre + ".attn.in_proj_bias");
    plan::Op& a = g.op(OpCode::kClipAttention, {qkv, b.lengths, b.offsets}, {att});
    a.io[ClipAttentionIo::lengths] = b.lengths, a.io[ClipAttentionIo::offsets] = b.offsets;
    a.label = pre + ".attn";
    a.io[plan::ops::ClipAttentionIo::qkv] = qkv, a.io[plan::ops::ClipAttentionIo::out] = att, a.M = rows, a.K = w,
    a.heads = tc.heads, a.attention = &attention_variant(g.isa());
    g.linear(pre + ".attn.out_proj", att, x, rows, w, w, Epilogue::kBiasResidual);
    // x += c_proj(QuickGELU(c_fc(ln_2(x)))).
    g.layernorm(pre + ".ln_2", x, n, rows, w);
    g.linear(pre + ".mlp.c_fc", n, hid, rows, w, 4 * w, Epilogue::kBias);
    plan::Op& q = g.op(OpCode::kQuickGelu, {hid}, {hid});
    q.label = pre + ".mlp.gelu";
    q.io[plan::ops::QuickGeluIo::x] = hid, q.M = rows, q.N = 4 * w, q.activation = &g.activation();
    g.linear(pre + ".mlp.c_proj", hid, x, rows, 4 * w, w, Epilogue::kBiasResidual);
  }
  plan::Op& o = g.op(OpCode::kClipGather, {x, b.lengths, b.offsets}, {features});
  o.io[ClipGatherIo::lengths] = b.lengths, o.io[ClipGatherIo::offsets] = b.offsets;
  o.label = "text.clip.eot";
  o.io[plan::ops::ClipGatherIo::x] = x, o.io[plan::ops::ClipGatherIo::features] = features, o.K = w;
}

}  // namespace

namespace {
plan::Plan shapes_only_clip_plan(const Config& cfg) {
  AlignedFloats none;
  ClipExternals b;
  return plan::build(nullptr, Isa::kScalar, Precision::kF32, none, [&](Builder& g) { build_clip_graph(g, cfg, b); });
}
plan::Vars clip_vars(int rows) {
  plan::Vars v{};
  v[static_cast<int>(Var::kClipRows)] = rows;
  v[static_cast<int>(Var::kLabels)] = 1;
  return v;
}
}  // namespace

std::vector<GemmShape> clip_gemm_shapes(const Config& cfg, int rows) {
  return plan::gemm_shapes(shapes_only_clip_plan(cfg), clip_vars(rows));
}

std::vector<plan::OpShape> clip_op_shapes(const Config& cfg, plan::OpCode code, int rows) {
  return plan::op_shapes(shapes_only_clip_plan(cfg), clip_vars(rows), code);
}

namespace {
std::shared_ptr<team::Team> new_team(int threads) {
  if (threads < 1) throw Error("clip tower: threads must be >= 1, got " + std::to_string(threads));
  return std::make_shared<team::Team>(threads);
}
}  // namespace

ClipTower::ClipTower(std::shared_ptr<const Model> model, int threads, Isa isa, Precision precision)
    : ClipTower(std::move(model), new_team(threads), isa, precision) {}

ClipTower::ClipTower(std::shared_ptr<const Model> model, std::shared_ptr<team::Team> team, Isa isa, Precision precision)
    : model_(std::move(model)), team_(std::move(team)) {
  const Config& cfg = model_->config;
  if (!cfg.offline() || !model_->params.has_clip())
    throw Error(model_->path + ": no text.clip.* tensors, so no CLIP tower (use a label bank)");
  check_fast_engine_limits(cfg, model_->path);
  plan_ = plan::build(&model_->params, isa, precision, packed_, [&](Builder& g) {
    ClipExternals b;
    build_clip_graph(g, cfg, b);
    bufs_ = {b.tokens, b.lengths, b.offsets, b.features};
  });
  plan::plan_arena(plan_, arena_, run_);
  len_.resize(cfg.max_labels);
  off_.resize(cfg.max_labels);
  // int32 externals, read as int32 by the ops (plan::Run)
  run_.bufs[bufs_.lengths] = reinterpret_cast<float*>(len_.data());
  run_.bufs[bufs_.offsets] = reinterpret_cast<float*>(off_.data());
}

ClipTower::ClipTower(const Model& model, int threads, Isa isa, Precision precision)
    : ClipTower(std::shared_ptr<const Model>(std::shared_ptr<const Model>(), &model), threads, isa, precision) {}

void ClipTower::run(const int32_t* tokens, int n, float* features) {
  const Config& cfg = model_->config;
  const TextConfig& tc = *cfg.text;
  if (n < 0 || n > cfg.max_labels)
    throw Error("clip tower: " + std::to_string(n) + " labels, expected 0.." + std::to_string(cfg.max_labels));
  int rows = 0;
  for (int i = 0; i < n; ++i) {
    const int32_t* t = tokens + static_cast<size_t>(i) * tc.context;
    int eot = -1;
    for (int j = 0; j < tc.context; ++j) {
      if (t[j] < 0 || t[j] >= tc.vocab)
        throw Error("label_tokens: label " + std::to_string(i) + " has token id " + std::to_string(t[j]) +
                    " at position " + std::to_string(j) + ", outside the vocabulary [0, " + std::to_string(tc.vocab) +
                    ")");
      if (eot < 0 && t[j] == tc.eot) eot = j;
    }
    if (eot < 0)
      throw Error("label_tokens: label " + std::to_string(i) + " has no EOT token (" + std::to_string(tc.eot) + ")");
    len_[i] = eot + 1;
    off_[i] = rows;
    rows += eot + 1;
  }
  last_rows_ = rows;
  last_full_rows_ = static_cast<int64_t>(n) * tc.context;
  if (n == 0) return;
  run_.bufs[bufs_.tokens] = reinterpret_cast<float*>(const_cast<int32_t*>(tokens));  // read only
  run_.bufs[bufs_.features] = features;
  run_.vars = {};
  run_.vars[static_cast<int>(Var::kLabels)] = n;
  run_.vars[static_cast<int>(Var::kClipRows)] = rows;
  plan::run_plan(plan_, run_, *team_, nullptr, nullptr);
}

}  // namespace imutext
