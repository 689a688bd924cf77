#include "model/graph/session.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>

#include "kernels/activation/activation.h"
#include "kernels/attention/attention.h"
#include "kernels/layernorm/layernorm.h"
#include "kernels/pose/pose.h"
#include "model/text/clip.h"
#include "model/drivers/preprocess.h"
#include "model/graph/team.h"

namespace imutext {
namespace {

using team::Range;
using team::round_up;
using team::share;
using Linear = CompiledModel::Linear;
using Norm = CompiledModel::Norm;
using Block = CompiledModel::Block;

void linear(const Linear& l, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int tid, int nt) {
  team::linear(l.w, x, M, ldx, y, ldy, e, tid, nt);
}
void layernorm(const Norm& n, const float* x, int rows, float* y, int tid, int nt) {
  team::layernorm(n.g, n.b, n.dim, x, rows, y, tid, nt);
}

// Per-op timing (SessionOptions::profile): thread 0 charges the time since its last
// lap to the kind of op that just ended; barriers are charged as waiting.
struct Lap {
  bool on;
  SessionProfile* p;
  std::chrono::steady_clock::time_point t = std::chrono::steady_clock::now();
  double since_last() {
    const auto n = std::chrono::steady_clock::now();
    const double d = std::chrono::duration<double, std::milli>(n - t).count();
    t = n;
    return d;
  }
  void operator()(OpKind k) {
    if (on) p->ms[static_cast<int>(k)] += since_last();
  }
  // A GEMM just ended: its kind's total and its shape's row.
  void gemm(int M, int K, int N) {
    if (!on) return;
    const double d = since_last();
    p->ms[static_cast<int>(OpKind::kGemm)] += d;
    for (SessionProfile::Gemm& g : p->gemms)
      if (g.M == M && g.K == K && g.N == N) {
        g.ms += d, ++g.calls;
        return;
      }
    if (p->gemms.size() < p->gemms.capacity()) p->gemms.push_back({M, K, N, d, 1});
  }
};

// Named intermediates for numerics checks (Session::set_trace): thread 0 reports the
// buffer once every thread has finished writing it, and the team waits until it has
// been read. Off (the default) this is one branch per point.
#define TRACE(name, ptr, ...)                                                \
  if (trace_) {                                                              \
    if (tid == 0) trace_(name, ptr, std::vector<int64_t>{__VA_ARGS__});      \
    _Pragma("omp barrier");                                                  \
  }

#define BARRIER                  \
  {                              \
    _Pragma("omp barrier");      \
    lap(OpKind::kBarrier);       \
  }

}  // namespace

// ---- storage ---------------------------------------------------------------------------
AlignedFloats::AlignedFloats(size_t n) : n_(n) {
  void* p = std::aligned_alloc(64, std::max<size_t>(round_up(n) * sizeof(float), 64));
  if (!p) throw Error("out of memory allocating " + std::to_string(n * sizeof(float)) + " bytes");
  std::memset(p, 0, round_up(n) * sizeof(float));
  p_.reset(static_cast<float*>(p));
}
void AlignedFloats::Free::operator()(float* p) const { std::free(p); }

// ---- plan: CompiledModel ---------------------------------------------------------------
namespace {

// Lays out everything the plan owns in one buffer: first count, then fill.
class Packer {
 public:
  Packer(const Params& p, Isa isa) : p_(p), isa_(isa) {}
  void begin_fill(float* base) { base_ = base, off_ = 0, filling_ = true; }
  size_t floats() const { return off_; }

  Linear linear(const std::string& prefix, int N, int K, bool bias = true) {
    const size_t n = gemm_packed_floats(N, K, isa_);
    float* dst = take(n);
    if (dst) gemm_pack(p_.ptr(prefix + ".weight"), bias ? p_.ptr(prefix + ".bias") : nullptr, N, K, isa_, dst);
    return {gemm_packed(dst, N, K, isa_)};
  }
  Norm norm(const std::string& prefix, int dim) {
    return {p_.ptr(prefix + ".weight"), p_.ptr(prefix + ".bias"), dim};
  }
  float* take(size_t n) {
    float* r = filling_ ? base_ + off_ : nullptr;
    off_ += round_up(n);
    return r;
  }

 private:
  const Params& p_;
  Isa isa_;
  float* base_ = nullptr;
  size_t off_ = 0;
  bool filling_ = false;
};

}  // namespace

void check_fast_engine_limits(const Config& c, const std::string& source) {
  auto over = [&](const std::string& key, const std::string& what, int v, int limit) {
    if (v <= limit) return;
    throw Error(source + ": imutext.config: key '" + key + "' gives " + what + " " + std::to_string(v) +
                ", above the fast engine's limit of " + std::to_string(limit) +
                " (kernels/attention.h); the plain engine (--engine plain) has no such limit");
  };
  over("sensor_dim", "a UGSA head width (sensor_dim / sensor_heads) of", c.sensor_dim / c.sensor_heads,
       kUgsaMaxHeadDim);
  for (int s = 0; s < c.stages(); ++s) {
    const std::string at = " at stage " + std::to_string(s) + " of";
    over("window", "an attention window" + at, c.stage_window(s), kAttnMaxWindow);
    over("heads", "a head width (stage width / heads)" + at, c.stage_width(s) / c.heads[s], kAttnMaxHeadDim);
  }
  if (!c.offline()) return;
  const TextConfig& t = *c.text;
  // Text self-attention and fusion cross-attention see the labels plus the CLS token.
  over("max_labels", "attention keys (max_labels + 1):", c.max_labels + 1, kAttnMaxKeys);
  over("text.heads", "a head width (text.width / text.heads) of", t.width / t.heads, kAttnMaxHeadDim);
  over("text.context", "CLIP attention keys (text.context):", t.context, kAttnMaxKeys);
  over("fusion.heads", "a head width (dim / fusion.heads) of", c.dim / c.fusion->heads, kAttnMaxHeadDim);
}

std::shared_ptr<const CompiledModel> CompiledModel::compile(const Model& m, Isa isa) {
  check_fast_engine_limits(m.config, m.path);
  std::shared_ptr<CompiledModel> cm(new CompiledModel(m, isa));
  const Config& cfg = m.config;
  const Params& p = m.params;
  const int T = cfg.frames, C = cfg.dim, c = cfg.sensor_dim;
  Packer pk(p, isa);
  // Two passes over the same code: the first counts floats, the second fills them.
  for (int pass = 0; pass < 2; ++pass) {
    if (pass == 1) {
      cm->packed_ = AlignedFloats(pk.floats());
      pk.begin_fill(cm->packed_.data());
    }
    auto transformer_block = [&](const std::string& pre, int D, int hidden, const char* attn) {
      Block b;
      b.norm1 = pk.norm(pre + ".norm1", D);
      b.norm2 = pk.norm(pre + ".norm2", D);
      b.qkv = pk.linear(pre + "." + attn + ".qkv", 3 * D, D);
      b.proj = pk.linear(pre + "." + attn + ".proj", D, D);
      b.fc1 = pk.linear(pre + ".mlp.fc1", hidden, D);
      b.fc2 = pk.linear(pre + ".mlp.fc2", D, hidden);
      return b;
    };
    auto window_table = [&](Block& b, const std::string& bias, int L, int heads, int window, int shift) {
      b.shift = shift;
      float* t = pk.take(window_attention_table_floats(L, heads, window));
      if (t) window_attention_table(p.ptr(bias), L, heads, window, cfg.window, shift, t);
      b.table = t;
    };
    cm->unc_fc1 = pk.linear("sensor.unc.fc1", cfg.unc_hidden, 72);
    cm->unc_fc2 = pk.linear("sensor.unc.fc2", 72, cfg.unc_hidden);
    cm->embed_w = p.ptr("sensor.embed.weight");
    if (float* add = pk.take(6 * c)) {
      for (int i = 0; i < 6 * c; ++i) add[i] = p.ptr("sensor.embed.bias")[i] + p.ptr("sensor.pos")[i];
      cm->embed_add = add;
    }
    cm->sensor_blocks.clear();
    for (int b = 0; b < cfg.sensor_depth; ++b)
      cm->sensor_blocks.push_back(transformer_block("sensor.blocks." + std::to_string(b), c, cfg.sensor_mlp, "attn"));
    cm->sensor_norm = pk.norm("sensor.norm", c);

    cm->stages.clear();
    for (int s = 0; s < cfg.stages(); ++s) {
      Stage st{cfg.stage_tokens(s), cfg.stage_width(s), cfg.heads[s], cfg.stage_window(s), {}, {}, {}};
      for (int b = 0; b < cfg.depths[s]; ++b) {
        const std::string pre = "htt.stages." + std::to_string(s) + ".blocks." + std::to_string(b);
        Block blk = transformer_block(pre, st.D, cfg.mlp_ratio * st.D, "attn");
        const int shift = (b % 2 == 1 && cfg.stage_shifts(s)) ? st.window / 2 : 0;
        window_table(blk, pre + ".attn.rel_bias", st.L, st.heads, st.window, shift);
        st.blocks.push_back(blk);
      }
      if (s + 1 < cfg.stages()) {
        const std::string pre = "htt.stages." + std::to_string(s) + ".merge";
        st.merge_norm = pk.norm(pre + ".norm", 2 * st.D);
        st.merge = pk.linear(pre + ".reduction", 2 * st.D, 2 * st.D, /*bias=*/false);
      }
      cm->stages.push_back(std::move(st));
    }
    const int Dl = cfg.stage_width(cfg.stages() - 1);
    cm->htt_norm = pk.norm("htt.norm", Dl);
    cm->restore = pk.linear("htt.restore", Dl, Dl);
    cm->cls = pk.linear("htt.cls", C, C);

    if (cfg.offline()) {
      const TextConfig& tc = *cfg.text;
      cm->text_blocks.clear();
      for (int b = 0; b < tc.layers; ++b)
        cm->text_blocks.push_back(transformer_block("text.blocks." + std::to_string(b), tc.width, tc.mlp, "attn"));
      cm->text_norm = pk.norm("text.norm", tc.width);
      cm->text_proj = pk.linear("text.proj", C, tc.width);
      cm->text_cls = p.ptr("text.cls");
      cm->text_group = p.ptr("text.group");
      cm->fusion_group1 = p.ptr("fusion.group") + C;
      if (float* add = pk.take(static_cast<size_t>(T) * C)) {
        for (int t = 0; t < T; ++t) {
          sinusoid(t, C, add + static_cast<size_t>(t) * C, false);
          for (int d = 0; d < C; ++d) add[t * C + d] += p.ptr("fusion.group")[d];
        }
        cm->fusion_add = add;
      }
      cm->fusion_blocks.clear();
      for (int b = 0; b < cfg.fusion->depth; ++b) {
        const std::string pre = "fusion.blocks." + std::to_string(b);
        Block blk = transformer_block(pre, C, cfg.mlp_ratio * C, "wattn");
        blk.norm_text = pk.norm(pre + ".norm_text", C);
        blk.norm3 = pk.norm(pre + ".norm3", C);
        blk.xq = pk.linear(pre + ".xattn.q", C, C);
        blk.xkv = pk.linear(pre + ".xattn.kv", 2 * C, C);
        blk.xproj = pk.linear(pre + ".xattn.proj", C, C);
        window_table(blk, pre + ".wattn.rel_bias", T, cfg.fusion->heads, cfg.stage_window(0), 0);
        cm->fusion_blocks.push_back(blk);
      }
    }
    cm->head_fc1 = pk.linear("head.fc1", C, C);
    cm->head_fc2 = pk.linear("head.fc2", cfg.head_out(), C);
  }
  return cm;
}

double CompiledModel::window_flops(int n_labels) const {
  const Config& cfg = config();
  const double T = cfg.frames, C = cfg.dim, c = cfg.sensor_dim;
  auto lin = [](double M, double N, double K) { return 2 * M * N * K; };
  double f = lin(T, cfg.unc_hidden, 72) + lin(T, 72, cfg.unc_hidden) + lin(T * 6, c, 12);
  for (int b = 0; b < cfg.sensor_depth; ++b)
    f += lin(6 * T, 4 * c, c) + lin(6 * T, 2 * cfg.sensor_mlp, c) + 2 * (2 * T * 36 * c);
  for (int s = 0; s < cfg.stages(); ++s) {
    const double L = cfg.stage_tokens(s), D = cfg.stage_width(s), I = cfg.stage_window(s);
    f += cfg.depths[s] * (lin(L, 4 * D, D) + lin(L, 2 * cfg.mlp_ratio * D, D) + 2 * (2 * L * I * D));
    if (s + 1 < cfg.stages()) f += lin(L / 2, 2 * D, 2 * D);
  }
  const double Dl = cfg.stage_width(cfg.stages() - 1);
  f += lin(cfg.stage_tokens(cfg.stages() - 1), Dl, Dl);
  if (cfg.offline()) {
    const double n = n_labels + 1, w = cfg.text->width;
    f += lin(1, C, C);
    f += cfg.text->layers * (lin(n, 4 * w, w) + lin(n, 2 * cfg.text->mlp, w) + 2 * (2 * n * n * w));
    f += lin(n, C, w);
    f += cfg.fusion->depth * (lin(T, 4 * C, C) + 2 * (2 * T * cfg.stage_window(0) * C) + lin(T, 2 * C, C) +
                              lin(n, 2 * C, C) + 2 * (2 * T * n * C) + lin(T, 2 * cfg.mlp_ratio * C, C));
  }
  f += lin(T, C, C) + lin(T, cfg.head_out(), C);
  return f;
}

// ---- run: Session ----------------------------------------------------------------------
Session::Session(std::shared_ptr<const CompiledModel> cm, SessionOptions opt)
    : cm_(std::move(cm)), opt_(opt) {
  if (opt_.threads < 1) throw Error("session: threads must be >= 1, got " + std::to_string(opt_.threads));
  if (opt_.profile) profile_.gemms.reserve(128);  // more than the distinct shapes of any graph
  const Config& cfg = cm_->config();
  const size_t T = cfg.frames, R = T * cfg.dim;
  size_t hid = std::max({static_cast<size_t>(cfg.mlp_ratio) * R, T * 6 * cfg.sensor_mlp,
                         T * cfg.unc_hidden, R});
  size_t nmax = 0, w = 0, tmlp = 0;
  if (cfg.offline()) nmax = cfg.max_labels + 1, w = cfg.text->width, tmlp = cfg.text->mlp;
  // Buffers by role, each reused by every op of that role: the residual stream x, its
  // normed copy n, qkv, attention output, MLP hidden; the text side likewise.
  const size_t sizes[] = {R, R, 3 * R, R, hid, T * 72, T * 6, nmax * 2 * cfg.dim, nmax * cfg.dim,
                          nmax * cfg.dim, nmax * w, nmax * w, nmax * 3 * w, nmax * w, nmax * tmlp,
                          static_cast<size_t>(cfg.dim), static_cast<size_t>(cfg.dim)};
  float** ptrs[] = {&x_, &n_, &qkv_, &att_, &hid_, &sigma_, &u_, &kv_, &m_, &mt_, &tx_, &tn_,
                    &tqkv_, &tatt_, &thid_, &mean_, &cls_};
  size_t total = 0;
  for (size_t s : sizes) total += round_up(s);
  arena_ = AlignedFloats(total);
  size_t off = 0;
  for (size_t i = 0; i < std::size(sizes); ++i) {
    *ptrs[i] = arena_.data() + off;
    off += round_up(sizes[i]);
  }
  if (cfg.offline() && cm_->model().params.has_clip()) {
    tower_ = std::make_unique<ClipTower>(cm_->model(), opt_.threads, cm_->isa());
    clip_.assign(static_cast<size_t>(cfg.max_labels) * cfg.text->width, 0.f);
  }
  out_.sigma.assign(T * 72, 0.f);
  out_.head_out.assign(T * cfg.head_out(), 0.f);
  out_.rotmat.assign(T * 135, 0.f);
}

Session::~Session() = default;
Session::Session(Session&&) noexcept = default;

const WindowOutputs& Session::run(const float* imu, const WindowLabels* labels) {
  const Config& cfg = cm_->config();
  // Input scan (T·72 floats, cheap next to the graph): a NaN or Inf reading would turn
  // every output it reaches into NaN, so the window is refused, naming frame and sensor.
  const std::string& source = cm_->model().path;
  check_window_inputs(cfg, imu, labels, source);
  const float* clip = nullptr;  // [n, width] CLIP features: from the bank or the tower
  if (labels) {
    clip = labels->clip.data();
    if (labels->clip.empty()) {
      // Token ids only: the session's CLIP tower (optimised kernels, no allocation).
      if (!tower_) throw Error(source + ": labels given as tokens, but the model has no CLIP tower; give bank features");
      tower_->run(labels->tokens.data(), labels->n, clip_.data());
      clip = clip_.data();
    }
  }
  const int nt = opt_.threads;
  if (opt_.profile) ++profile_.windows;
  if (nt == 1) {
    forward(0, 1, imu, labels, clip);
  } else {
#pragma omp parallel num_threads(nt)
    forward(omp_get_thread_num(), omp_get_num_threads(), imu, labels, clip);
  }
  check_window_outputs(cfg, out_, source);
  return out_;
}

// SPEC §3–§7, section by section. Every op is split by (tid, nt); BARRIER marks where
// an op reads what another thread wrote.
void Session::forward(int tid, int nt, const float* imu, const WindowLabels* labels, const float* clip) {
  const CompiledModel& cm = *cm_;
  const Config& cfg = cm.config();
  const int T = cfg.frames, C = cfg.dim, c = cfg.sensor_dim, Y = cfg.head_out();
  const Range frames = share(T, tid, nt);
  // Local copies: the residual stream and its normed copy swap roles once (below).
  float* x = x_;
  float* n = n_;
  Lap lap{opt_.profile && tid == 0, &profile_};
  // A Linear of this thread's share, then its lap (per shape when profiling).
  const auto mm = [&](const Linear& l, const float* in, int M, int ldx, float* y, int ldy, Epilogue e) {
    linear(l, in, M, ldx, y, ldy, e, tid, nt);
    lap.gemm(M, l.w.K, l.w.N);
  };
  // The two pre-LN sub-blocks every transformer block of the model is made of.
  // x += proj(attention(qkv(LN1(x)))), `attend` doing this thread's share of the attention:
  const auto attention_block = [&](const Block& b, float* xs, float* ns, float* qkv, float* att, int rows, int D,
                                   const auto& attend) {
    layernorm(b.norm1, xs, rows, ns, tid, nt);
    lap(OpKind::kNorm);
    BARRIER
    mm(b.qkv, ns, rows, D, qkv, 3 * D, Epilogue::kBias);
    BARRIER
    attend();
    lap(OpKind::kAttention);
    BARRIER
    mm(b.proj, att, rows, D, xs, D, Epilogue::kBiasResidual);
    BARRIER
  };
  // x += fc2(GELU(fc1(norm(x)))).
  const auto mlp_block = [&](const Block& b, const Norm& norm, float* xs, float* ns, float* hid, int rows, int D,
                             int hidden) {
    layernorm(norm, xs, rows, ns, tid, nt);
    lap(OpKind::kNorm);
    BARRIER
    mm(b.fc1, ns, rows, D, hid, hidden, Epilogue::kBiasGelu);
    BARRIER
    mm(b.fc2, hid, rows, hidden, xs, D, Epilogue::kBiasResidual);
    BARRIER
  };

  // §3.1 Uncertainty σ = softplus(fc2(GELU(fc1(x)))) + floor; u_k = Σ σ per sensor.
  mm(cm.unc_fc1, imu, T, 72, hid_, cfg.unc_hidden, Epilogue::kBiasGelu);
  BARRIER
  mm(cm.unc_fc2, hid_, T, cfg.unc_hidden, sigma_, 72, Epilogue::kBias);
  BARRIER
  for (int t = frames.b; t < frames.e; ++t) {
    float* s = sigma_ + t * 72;
    softplus_floor(s, 72, cfg.sigma_floor);
    for (int k = 0; k < 6; ++k) {
      float acc = 0.f;
      for (int j = 0; j < 12; ++j) acc += s[k * 12 + j];
      u_[t * 6 + k] = acc;
    }
    // §3.3 Embedding z_s = x_s·E[s] + (e[s] + pos[s]), into x as [T·6, c].
    for (int k = 0; k < 6; ++k) {
      float* z = x + (t * 6 + k) * c;
      std::copy_n(cm.embed_add + k * c, c, z);
      for (int j = 0; j < 12; ++j) {
        const float v = imu[t * 72 + k * 12 + j];
        const float* e = cm.embed_w + (k * 12 + j) * c;
        for (int i = 0; i < c; ++i) z[i] += v * e[i];
      }
    }
  }
  lap(OpKind::kElementwise);
  BARRIER
  TRACE("sensor.u", u_, T, 6);
  TRACE("sensor.embed.out", x, T, 6, c);
  // §3.4 UGSA blocks.
  const int rows = T * 6;
  for (const Block& b : cm.sensor_blocks) {
    attention_block(b, x, n, qkv_, att_, rows, c,
                    [&] { ugsa_attention(qkv_, u_, T, c, cfg.sensor_heads, att_, frames.b, frames.e); });
    mlp_block(b, b.norm2, x, n, hid_, rows, c, cfg.sensor_mlp);
    TRACE("sensor.blocks." + std::to_string(&b - cm.sensor_blocks.data()) + ".out", x, T, 6, c);
  }
  // §3.5 O = flatten(LN(z)): [T·6, c] is [T, C]; written back into x for the HTT.
  layernorm(cm.sensor_norm, x, rows, n, tid, nt);
  lap(OpKind::kNorm);
  BARRIER
  std::swap(x, n);  // thread-local pointers: every thread swaps alike
  TRACE("sensor.out", x, T, C);

  // §4 HTT stages.
  for (size_t s = 0; s < cm.stages.size(); ++s) {
    const auto& st = cm.stages[s];
    const int L = st.L, D = st.D, items = st.heads * (L / st.window);
    for (const Block& b : st.blocks) {
      attention_block(b, x, n, qkv_, att_, L, D, [&] {
        const Range it = share(items, tid, nt);
        window_attention(qkv_, att_, L, D, st.heads, st.window, b.shift, b.table, it.b, it.e);
      });
      mlp_block(b, b.norm2, x, n, hid_, L, D, cfg.mlp_ratio * D);
      TRACE("htt.stages." + std::to_string(s) + ".blocks." + std::to_string(&b - st.blocks.data()) + ".out", x, L, D);
    }
    TRACE("htt.stages." + std::to_string(s) + ".out", x, L, D);
    if (s + 1 < cm.stages.size()) {
      // Patch merge: x [L, D] read as [L/2, 2D] (the pairs are adjacent rows).
      layernorm(st.merge_norm, x, L / 2, n, tid, nt);
      lap(OpKind::kNorm);
      BARRIER
      mm(st.merge, n, L / 2, 2 * D, x, 2 * D, Epilogue::kBias);
      BARRIER
      TRACE("htt.stages." + std::to_string(s) + ".merge.out", x, L / 2, 2 * D);
    }
  }
  // Restore: [T/2^(S−1), D_last] is [T, C] in memory.
  const auto& last = cm.stages.back();
  layernorm(cm.htt_norm, x, last.L, n, tid, nt);
  lap(OpKind::kNorm);
  BARRIER
  mm(cm.restore, n, last.L, last.D, x, last.D, Epilogue::kBias);
  BARRIER
  TRACE("htt.out", x, T, C);

  // Sensor CLS, cls(mean_t F), on thread 0: for the agreement score (offline models),
  // or when traced. Thread 0 also builds the text input next, so no barrier here.
  if ((labels || trace_) && tid == 0) {
    for (int i = 0; i < C; ++i) {
      float acc = 0.f;
      for (int t = 0; t < T; ++t) acc += x[t * C + i];
      mean_[i] = acc / T;
    }
    gemm(cm.cls.w, mean_, 1, C, cls_, C, Epilogue::kBias);
    lap.gemm(1, C, C);
  }
  TRACE("htt.cls.out", cls_, C);
  if (labels) {
    const int N = labels->n, w = cfg.text->width, R = N + 1;
    // §5 text: w̄_i = clip_i + sinusoid_w(time_i) + group[g_i], CLS first.
    if (tid == 0) {
      std::copy_n(cm.text_cls, w, tx_);
      for (int i = 0; i < N; ++i) {
        float* r = tx_ + static_cast<size_t>(i + 1) * w;
        const float* g = cm.text_group + labels->group[i] * w;
        std::copy_n(clip + static_cast<size_t>(i) * w, w, r);
        sinusoid(labels->time[i], w, r, true);
        for (int d = 0; d < w; ++d) r[d] += g[d];
      }
    }
    lap(OpKind::kElementwise);
    BARRIER
    TRACE("text.clip.out", clip, N, w);
    TRACE("text.in", tx_, R, w);
    for (const Block& b : cm.text_blocks) {
      attention_block(b, tx_, tn_, tqkv_, tatt_, R, w, [&] {
        const Range q = share(R, tid, nt);
        self_attention(tqkv_, R, w, cfg.text->heads, false, nullptr, tatt_, q.b, q.e);
      });
      mlp_block(b, b.norm2, tx_, tn_, thid_, R, w, cfg.text->mlp);
      TRACE("text.blocks." + std::to_string(&b - cm.text_blocks.data()) + ".out", tx_, R, w);
    }
    layernorm(cm.text_norm, tx_, R, tn_, tid, nt);
    lap(OpKind::kNorm);
    BARRIER
    mm(cm.text_proj, tn_, R, w, m_, C, Epilogue::kBias);
    BARRIER
    TRACE("text.out", m_, R, C);
    // §6 fusion inputs. sim = cos(F_cls, M_0) before m_ gets its group and sinusoid.
    if (tid == 0) {
      double ab = 0, aa = 0, bb = 0;
      for (int i = 0; i < C; ++i) ab += double(cls_[i]) * m_[i], aa += double(cls_[i]) * cls_[i], bb += double(m_[i]) * m_[i];
      out_.sim = static_cast<float>(ab / std::sqrt(std::max(aa * bb, 1e-16)));
      out_.has_sim = true;
      for (int i = 0; i < R; ++i) {
        float* r = m_ + static_cast<size_t>(i) * C;
        for (int d = 0; d < C; ++d) r[d] += cm.fusion_group1[d];
        if (i >= 1) sinusoid(labels->time[i - 1], C, r, true);
      }
    }
    for (int t = frames.b; t < frames.e; ++t)
      for (int d = 0; d < C; ++d) x[t * C + d] += cm.fusion_add[t * C + d];
    lap(OpKind::kElementwise);
    BARRIER
    TRACE("fusion.in", x, T, C);
    TRACE("fusion.text_in", m_, R, C);
    const int items = cfg.fusion->heads * (T / cfg.stage_window(0));
    for (const Block& b : cm.fusion_blocks) {
      layernorm(b.norm1, x, T, n, tid, nt);
      lap(OpKind::kNorm);
      layernorm(b.norm_text, m_, R, mt_, tid, nt);
      lap(OpKind::kNorm);
      BARRIER
      mm(b.qkv, n, T, C, qkv_, 3 * C, Epilogue::kBias);
      mm(b.xkv, mt_, R, C, kv_, 2 * C, Epilogue::kBias);
      BARRIER
      const Range it = share(items, tid, nt);
      window_attention(qkv_, att_, T, C, cfg.fusion->heads, cfg.stage_window(0), 0, b.table, it.b, it.e);
      lap(OpKind::kAttention);
      BARRIER
      mm(b.proj, att_, T, C, x, C, Epilogue::kBiasResidual);
      BARRIER
      layernorm(b.norm2, x, T, n, tid, nt);
      lap(OpKind::kNorm);
      BARRIER
      mm(b.xq, n, T, C, qkv_, C, Epilogue::kBias);
      BARRIER
      cross_attention(qkv_, kv_, T, R, C, cfg.fusion->heads, nullptr, att_, frames.b, frames.e);
      lap(OpKind::kAttention);
      BARRIER
      mm(b.xproj, att_, T, C, x, C, Epilogue::kBiasResidual);
      BARRIER
      mlp_block(b, b.norm3, x, n, hid_, T, C, cfg.mlp_ratio * C);
      TRACE("fusion.blocks." + std::to_string(&b - cm.fusion_blocks.data()) + ".out", x, T, C);
    }
    TRACE("fusion.out", x, T, C);
  }

  // §7 head and 6D → rotation matrices.
  mm(cm.head_fc1, x, T, C, n, C, Epilogue::kBiasGelu);
  BARRIER
  mm(cm.head_fc2, n, T, C, out_.head_out.data(), Y, Epilogue::kBias);
  BARRIER
  TRACE("head.out", out_.head_out.data(), T, Y);
  for (int t = frames.b; t < frames.e; ++t) {
    std::copy_n(sigma_ + t * 72, 72, out_.sigma.data() + t * 72);
    rot6d_to_rotmat(out_.head_out.data() + t * Y, 15, out_.rotmat.data() + t * 135);  // 15 joints
  }
  lap(OpKind::kElementwise);
}

}  // namespace imutext
