#include "model/graph/plan.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <tuple>

#include "model/graph/ops/ops.h"
#include "model/graph/team.h"

namespace imutext {

using team::Range;
using team::share;

namespace plan {

// ---- builder ---------------------------------------------------------------------------

int Builder::buffer(const std::string& name, size_t floats) {
  plan_.buffers.push_back({name, floats, false});
  return static_cast<int>(plan_.buffers.size()) - 1;
}
int Builder::external(const std::string& name) {
  plan_.buffers.push_back({name, 0, true});
  return static_cast<int>(plan_.buffers.size()) - 1;
}
float* Builder::take(size_t n) {
  float* r = base_ ? base_ + off_ : nullptr;
  off_ += round_up_floats(n);
  return r;
}

const float* Builder::constant(const std::string& name) {
  if (!p_) return nullptr;
  const size_t n = p_->size(name);
  float* dst = take(n);
  std::vector<float> scratch;
  if (dst) {
    const auto src = p_->read(name, 0, n, scratch);
    std::copy(src.begin(), src.end(), dst);
  }
  return dst;
}

void Builder::tail(size_t first) {
  for (size_t i = first; i < plan_.ops.size(); ++i) {
    Op& o = plan_.ops[i];
    if (o.trace_only) continue;
    if (!op_info(o.code).tail_ok || o.M.var != Var::kNone || units_ <= 0 || o.M.fixed % units_ != 0)
      throw std::logic_error("plan: " + o.label + " cannot be in the tail (not row-local by units)");
    o.tail_units = units_;
  }
}

Op& Builder::op(OpCode code, std::vector<int> reads, std::vector<int> writes) {
  Op o{};
  const OpInfo& info = op_info(code);
  o.code = code, o.kind = info.kind, o.split = info.split;
  o.reads = std::move(reads), o.writes = std::move(writes);
  plan_.ops.push_back(std::move(o));
  return plan_.ops.back();
}

void Builder::trace(const std::string& name, int buf, std::vector<Dim> shape) {
  plan_.ops.back().traces.push_back({name, buf, std::move(shape)});
}

void Builder::linear(const std::string& prefix, int in, int out, Dim M, int K, int N, Epilogue e, bool bias,
                     std::string weight, std::string bias_name) {
  if (weight.empty()) weight = prefix + ".weight";
  if (bias_name.empty()) bias_name = prefix + ".bias";
  std::vector<int> reads{in};
  if (e == Epilogue::kBiasResidual) reads.push_back(out);
  Op& o = op(OpCode::kLinear, std::move(reads), {out});
  o.label = prefix;
  o.io[ops::LinearIo::x] = in, o.io[ops::LinearIo::y] = out;
  o.M = M, o.K = K, o.N = N, o.epilogue = e;
  o.ldx = K, o.ldy = N, o.bias = bias;
  o.w = pack(weight, bias ? bias_name : "", N, K);
  o.gemm = gemm();
}

void Builder::linear_packed(const std::string& label, PackedGemm w, GemmFn gemm, int in, size_t x_off, int ldx, int out,
                            size_t y_off, int ldy, Dim M, Epilogue e) {
  std::vector<int> reads{in};
  if (e == Epilogue::kBiasResidual) reads.push_back(out);
  Op& o = op(OpCode::kLinear, std::move(reads), {out});
  o.label = label;
  o.io[ops::LinearIo::x] = in, o.io[ops::LinearIo::y] = out;
  o.M = M, o.K = w.K, o.N = w.N, o.epilogue = e;
  o.ldx = ldx, o.ldy = ldy, o.x_off = x_off, o.y_off = y_off;
  o.w = w, o.gemm = gemm;
}

PackedGemm Builder::pack(const std::string& weight, const std::string& bias, int N, int K) {
  // The reduced precisions convert a call's rows of x on the stack (gemm.h).
  if (precision_ != Precision::kF32 && K > kGemmBf16MaxK)
    throw std::invalid_argument("imutext: " + weight + ": K = " + std::to_string(K) + " is past the " +
                                precision_name(precision_) + " GEMM's limit of " + std::to_string(kGemmBf16MaxK));
  const Isa isa = gemm_isa_;
  float* dst = take(gemm_packed_floats(N, K, isa, precision_));
  if (dst && p_) {
    // Panels are independent: packed 64 K weights at a time, each read out of the file
    // (16-bit files converted per chunk): the peak stays near the packed size.
    const int nr = gemm_nr(isa), rows = std::max(nr, (65536 / std::max(K, 1)) / nr * nr);
    std::vector<float> ws, bs;
    for (int n0 = 0; n0 < N; n0 += rows) {
      const int n = std::min(rows, N - n0);
      const size_t at = static_cast<size_t>(n0) * K, len = static_cast<size_t>(n) * K;
      const float* b = bias.empty() ? nullptr : p_->read(bias, n0, n, bs).data();
      gemm_pack(p_->read(weight, at, len, ws).data(), b, n, K, isa, dst + gemm_packed_floats(n0, K, isa, precision_),
                precision_);
    }
  }
  return gemm_packed(dst, N, K, isa, precision_);
}

void Builder::layernorm(const std::string& prefix, int in, int out, Dim rows, int dim, std::string gamma,
                        std::string beta) {
  if (gamma.empty()) gamma = prefix + ".weight";
  if (beta.empty()) beta = prefix + ".bias";
  Op& o = op(OpCode::kLayerNorm, {in}, {out});
  o.label = prefix;
  o.io[ops::LayerNormIo::x] = in, o.io[ops::LayerNormIo::y] = out, o.M = rows, o.K = dim;
  o.c[ops::LayerNormC::gamma] = constant(gamma), o.c[ops::LayerNormC::beta] = constant(beta);
  o.layernorm = layernorm_variant(isa_).run;
}

void Builder::ugsa(int qkv, int u, int out, Dim T, int c, int heads) {
  Op& o = op(OpCode::kUgsaAttention, {qkv, u}, {out});
  o.io[ops::UgsaIo::qkv] = qkv, o.io[ops::UgsaIo::u] = u, o.io[ops::UgsaIo::out] = out;
  o.M = T, o.K = c, o.heads = heads;
  o.attention = &attention_variant(isa_);
}

void Builder::window_attention(const std::string& rel_bias, int qkv, int out, int L, int D, int heads, int window,
                               int bias_window, int shift) {
  float* t = take(window_attention_table_floats(L, heads, window));
  if (t && p_) window_attention_table(p_->ptr(rel_bias), L, heads, window, bias_window, shift, t);
  Op& o = op(OpCode::kWindowAttention, {qkv}, {out});
  o.label = rel_bias;
  o.io[ops::AttentionIo::qkv] = qkv, o.io[ops::AttentionIo::out] = out;
  o.M = L, o.K = D, o.heads = heads, o.window = window, o.shift = shift, o.c[ops::WindowC::table] = t;
  o.attention = &attention_variant(isa_);
}

void Builder::self_attention(int qkv, int out, Dim L, int w, int heads) {
  Op& o = op(OpCode::kSelfAttention, {qkv}, {out});
  o.io[ops::AttentionIo::qkv] = qkv, o.io[ops::AttentionIo::out] = out;
  o.M = L, o.keys = L, o.K = w, o.heads = heads;
  o.attention = &attention_variant(isa_);
}

void Builder::cross_attention(int q, int kv, int out, int T, Dim Nk, int C, int heads) {
  Op& o = op(OpCode::kCrossAttention, {q, kv}, {out});
  o.io[ops::AttentionIo::qkv] = q, o.io[ops::AttentionIo::kv] = kv, o.io[ops::AttentionIo::out] = out;
  o.M = T, o.keys = Nk, o.K = C, o.heads = heads;
  o.attention = &attention_variant(isa_);
}

namespace {

// Ops whose rows are whole units of the window (Builder::frames): row-local row splits
// and row-split GEMMs with M a multiple of the units (the HTT's [T / 2^s, ·] ops as well
// as the [T, ·] ones), and every op whose rows count Var::kFrames (the per-frame sensor
// encoder: T frames in a window, a stream's new frames in a section run; its GEMMs split
// by units at any M, so its barriers hold for every frame count).
void derive_frames(Plan& p, int T, int units) {
  if (T <= 0 || units <= 0 || T % units != 0) return;
  for (Op& o : p.ops) {
    const int M = o.M.fixed;
    const bool per_frame = o.M.var == Var::kFrames && o.split != Split::kThread0;
    const bool rows =
        (o.split == Split::kRows && o.row_local()) || (o.split == Split::kGemm && M >= gemm_row_split(o.w.type));
    if (per_frame || (rows && o.M.var == Var::kNone && M > 0 && M % units == 0)) o.frames = T, o.units = units;
  }
}

// A barrier follows an op when the next op reads what another thread may have written
// since the last barrier, or writes what another may have read or written: thread 0
// after thread 0 needs none (one thread, program order), nor a by-frames op after
// by-frames ops that laid the buffer out alike (each thread keeps to its own frames'
// floats in both; the same buffer holds [T, 128] in one op and [T·6, 64] in another,
// and then a frame's floats differ).
void derive_barriers(Plan& p) {
  const size_t nb = p.buffers.size();
  // Who touched a buffer since the last barrier: bit 0 the team (any split), bit 1
  // thread 0 alone, bit 2 the team by frames, with `width` floats per unit (kMixed:
  // read with several).
  constexpr size_t kMixed = ~size_t{0};
  std::vector<uint8_t> wr(nb), rd(nb);
  std::vector<size_t> width(nb);
  auto who = [](const Op& o) -> uint8_t { return o.split == Split::kThread0 ? 2 : o.frames ? 4 : 1; };
  auto hazard = [&](const Op& o) {
    const uint8_t other = 7 & ~(who(o) == 1 ? 0 : who(o));  // what this op conflicts with
    auto frames_clash = [&](int b, uint8_t seen) {
      const size_t w = o.unit_floats(b);
      return who(o) == 4 && (seen & 4) && (w == 0 || width[b] != w);
    };
    for (int b : o.reads)
      if ((wr[b] & other) || frames_clash(b, wr[b])) return true;
    for (int b : o.writes)
      if (((wr[b] | rd[b]) & other) || frames_clash(b, wr[b] | rd[b])) return true;
    return false;
  };
  auto touch = [&](const Op& o, int b) {
    if (who(o) != 4) return;
    const size_t w = o.unit_floats(b);
    width[b] = width[b] == 0 ? w : width[b] == w ? w : kMixed;
  };
  // Trace-only ops are left out: they run only when tracing, and then between two
  // barriers of their own (run_ops).
  auto next = [&](size_t i) {
    while (i < p.ops.size() && p.ops[i].trace_only) ++i;
    return i;
  };
  for (size_t i = next(0); i < p.ops.size(); i = next(i + 1)) {
    Op& o = p.ops[i];
    for (int b : o.reads) rd[b] |= who(o), touch(o, b);
    for (int b : o.writes) wr[b] |= who(o), touch(o, b);
    const size_t j = next(i + 1);
    if (j < p.ops.size() && hazard(p.ops[j])) {
      o.barrier_after = true;
      std::fill(wr.begin(), wr.end(), 0);
      std::fill(rd.begin(), rd.end(), 0);
      std::fill(width.begin(), width.end(), 0);
    }
  }
}

}  // namespace

Plan build(const Params* params, Isa isa, Precision precision, AlignedFloats& packed,
           const std::function<void(Builder&)>& spec) {
  Builder fill(params, isa, precision);
  if (params) {  // shapes only: one pass, nothing packed
    Builder count(params, isa, precision);
    spec(count);
    packed = AlignedFloats(count.off_);
    fill.base_ = packed.data();
  }
  spec(fill);
  if (params) params->release_all();  // pages the tables built from get()'s views mapped
  fill.plan_.isa = isa;
  fill.plan_.precision = precision;
  fill.plan_.units = fill.units_;
  derive_frames(fill.plan_, fill.frames_, fill.units_);
  derive_barriers(fill.plan_);
  // A tail starts after a barrier: its first op may give a thread rows another wrote.
  const std::vector<Op>& ops = fill.plan_.ops;
  for (size_t i = 0, prev = SIZE_MAX; i < ops.size(); ++i) {
    if (ops[i].trace_only) continue;
    if (ops[i].tail_units) {
      if (prev != SIZE_MAX && !ops[prev].barrier_after)
        throw std::logic_error("plan: the tail starts at " + ops[i].label + " without a barrier before it");
      break;
    }
    prev = i;
  }
  return std::move(fill.plan_);
}

// ---- counts ----------------------------------------------------------------------------

std::vector<GemmShape> gemm_shapes(const Plan& p, const Vars& v) {
  std::vector<GemmShape> shapes;
  for (const Op& o : p.ops) {
    if (o.kind != OpKind::kGemm || o.trace_only) continue;
    const int M = o.M.at(v);
    bool seen = false;
    for (const GemmShape& s : shapes) seen |= s.M == M && s.K == o.K && s.N == o.N && s.epilogue == o.epilogue;
    if (!seen) shapes.push_back({M, o.K, o.N, o.epilogue, o.bias, o.flops(v), o.label});
  }
  return shapes;
}

std::vector<OpShape> op_shapes(const Plan& p, const Vars& v, OpCode code) {
  std::vector<OpShape> shapes;
  for (const Op& o : p.ops) {
    if (o.code != code || o.trace_only) continue;
    const OpShape s{o.code, o.M.at(v), o.K, o.N, o.keys.at(v), o.heads, o.window, o.shift, o.flops(v), o.label};
    bool seen = false;
    for (const OpShape& t : shapes)
      seen |= std::tie(s.M, s.K, s.N, s.keys, s.heads, s.window, s.shift) ==
              std::tie(t.M, t.K, t.N, t.keys, t.heads, t.window, t.shift);
    if (!seen) shapes.push_back(s);
  }
  return shapes;
}

size_t Plan::arena_floats() const {
  size_t n = 0;
  for (const Buffer& b : buffers) n += b.external ? 0 : round_up_floats(b.floats);
  return n;
}
int Plan::barriers() const {
  int n = 0;
  for (const Op& o : ops) n += o.barrier_after;
  return n;
}
double Plan::flops(const Vars& v) const {
  double f = 0;
  for (const Op& o : ops)
    if (!o.trace_only) f += o.flops(v);
  return f;
}

void Profile::reset(const Plan& p, int nt) {
  ms = {};
  windows = 0;
  threads = nt;
  op_ms.assign(p.ops.size(), 0.0);
  quant_ms.assign(p.ops.size(), 0.0);
  wait_ms.assign(static_cast<size_t>(nt) * p.ops.size(), 0.0);
  gemms.clear();
  gemms.reserve(p.ops.size());  // at most one shape per op: the run never allocates
}

void plan_arena(const Plan& p, AlignedFloats& arena, Run& run) {
  arena = AlignedFloats(p.arena_floats());
  run.bufs.assign(p.buffers.size(), nullptr);
  size_t off = 0;
  for (size_t i = 0; i < p.buffers.size(); ++i) {
    if (p.buffers[i].external) continue;
    run.bufs[i] = arena.data() + off;
    off += round_up_floats(p.buffers[i].floats);
  }
}

// ---- ops -------------------------------------------------------------------------------
namespace {

// One op on thread tid: its rows this run (a restricted tail: units [tail_begin,
// tail_end) from row row0), then the table's run function.
void exec(const Op& o, const Run& r, int tid, int nt, double* quant_ms) {
  int M = o.M.at(r.vars);
  size_t row0 = 0;
  int units = o.units;
  if (o.tail_units && r.tail_end > r.tail_begin) {
    const int per = M / o.tail_units;
    row0 = static_cast<size_t>(r.tail_begin) * per;
    units = r.tail_end - r.tail_begin;
    M = units * per;
  }
  op_info(o.code).run(o, OpArgs{r.bufs.data(), r, M, row0, units, tid, nt, quant_ms});
}

// Thread 0's clock: each op's time since the previous lap is charged to its kind, its
// index and (GEMMs) its shape; barrier waits to their own kind. Every thread's clock:
// its wait at the barrier after op i, into its own row of wait_ms.
struct Lap {
  Profile* p;
  int tid;
  std::chrono::steady_clock::time_point t = std::chrono::steady_clock::now();
  double since_last() {
    const auto n = std::chrono::steady_clock::now();
    const double d = std::chrono::duration<double, std::milli>(n - t).count();
    t = n;
    return d;
  }
  void op(const Op& o, size_t i, const Vars& v) {
    if (!p) return;
    if (tid != 0) {
      t = std::chrono::steady_clock::now();
      return;
    }
    const double d = since_last();
    p->ms[static_cast<int>(o.kind)] += d;
    p->op_ms[i] += d;
    if (o.kind != OpKind::kGemm) return;
    const int M = o.M.at(v);
    for (Profile::Gemm& g : p->gemms)
      if (g.M == M && g.K == o.K && g.N == o.N) {
        g.ms += d, ++g.calls;
        return;
      }
    if (p->gemms.size() < p->gemms.capacity()) p->gemms.push_back({M, o.K, o.N, d, 1});
  }
  void barrier(size_t i) {
    if (!p) return;
    const double d = since_last();
    p->wait_ms[static_cast<size_t>(tid) * p->op_ms.size() + i] += d;
    if (tid == 0) p->ms[static_cast<int>(OpKind::kBarrier)] += d;
  }
};

void run_ops(const Plan& p, const Run& r, size_t begin, size_t end, team::Team& team, int tid, Profile* profile,
             const TraceFn* trace) {
  const int nt = team.active();
  Lap lap{profile, tid};
  const bool tracing = trace && *trace;
  for (size_t i = begin; i < end; ++i) {
    const Op& o = p.ops[i];
    if (o.trace_only) {
      if (!tracing) continue;
      team.barrier();  // the derived barriers leave trace-only ops out (derive_barriers)
    }
    exec(o, r, tid, nt, profile && tid == 0 ? &profile->quant_ms[i] : nullptr);
    lap.op(o, i, r.vars);
    if (o.barrier_after || o.trace_only) {
      team.barrier();
      lap.barrier(i);
    }
    // Traced: every thread has finished the op, thread 0 reports, the team waits until
    // it has been read (tracing allocates; it is for numerics checks, not speed).
    if (tracing && !o.traces.empty()) {
      if (!o.barrier_after && !o.trace_only) team.barrier();
      if (tid == 0)
        for (const Trace& t : o.traces) {
          std::vector<int64_t> shape;
          for (const Dim& d : t.shape) shape.push_back(d.at(r.vars));
          (*trace)(t.name, r.bufs[t.buf], std::move(shape));
        }
      team.barrier();
    }
  }
}

}  // namespace

void run_plan(const Plan& p, const Run& r, team::Team& team, Profile* profile, const TraceFn* trace) {
  if (profile) ++profile->windows;
  run_plan_ops(p, r, 0, p.ops.size(), team, profile, trace);
}

void run_plan_ops(const Plan& p, const Run& r, size_t begin, size_t end, team::Team& team, Profile* profile,
                  const TraceFn* trace) {
  struct Job {
    const Plan& p;
    const Run& r;
    size_t begin, end;
    team::Team& team;
    Profile* profile;
    const TraceFn* trace;
  } job{p, r, begin, end, team, profile, trace};
  team.run(
      [](void* c, int tid) {
        const Job& j = *static_cast<const Job*>(c);
        run_ops(j.p, j.r, j.begin, j.end, j.team, tid, j.profile, j.trace);
      },
      &job);
}

}  // namespace plan
}  // namespace imutext
