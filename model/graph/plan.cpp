#include "model/graph/plan.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

#include "model/drivers/preprocess.h"
#include "model/graph/team.h"
#include "model/io/quote.h"

namespace imutext {

using team::Range;
using team::round_up;
using team::share;

AlignedFloats::AlignedFloats(size_t n) : n_(n) {
  void* p = std::aligned_alloc(64, std::max<size_t>(round_up(n) * sizeof(float), 64));
  if (!p) throw Error("out of memory allocating " + std::to_string(n * sizeof(float)) + " bytes");
  std::memset(p, 0, round_up(n) * sizeof(float));
  p_.reset(static_cast<float*>(p));
}
void AlignedFloats::Free::operator()(float* p) const { std::free(p); }

void check_fast_engine_limits(const Config& c, const std::string& source) {
  auto over = [&](const std::string& key, const std::string& what, int v, int limit) {
    if (v <= limit) return;
    throw Error(source + ": imutext.config: key '" + key + "' gives " + what + " " + std::to_string(v) +
                ", above the fast engine's limit of " + std::to_string(limit) +
                " (kernels/attention/attention.h); the plain engine (--engine plain) has no such limit");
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

const char* precision_name(Precision p) { return p == Precision::kBf16 ? "bf16" : "fp32"; }

Precision parse_precision(const std::string& s, const std::string& what) {
  if (s == "fp32") return Precision::kF32;
  if (s == "bf16") return Precision::kBf16;
  throw Error(what + " must be fp32 or bf16, got " + quote(s));
}

namespace plan {

const char* op_kind_name(OpKind k) {
  constexpr const char* names[] = {"gemm", "attention", "layernorm", "element-wise", "barrier wait"};
  return names[static_cast<int>(k)];
}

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
  off_ += round_up(n);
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
    const bool local = o.code == OpCode::kLinear || o.code == OpCode::kLayerNorm || o.code == OpCode::kPoseOutput;
    if (!local || o.M.var != Var::kNone || units_ <= 0 || o.M.fixed % units_ != 0)
      throw std::logic_error("plan: " + o.label + " cannot be in the tail (not row-local by units)");
    o.tail_units = units_;
  }
}

Op& Builder::op(OpCode code, OpKind kind, Split split, std::vector<int> reads, std::vector<int> writes) {
  Op o{};
  o.code = code, o.kind = kind, o.split = split;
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
  Op& o = op(OpCode::kLinear, OpKind::kGemm, Split::kGemm, std::move(reads), {out});
  o.label = prefix;
  o.in = in, o.out = out, o.M = M, o.K = K, o.N = N, o.epilogue = e;
  o.ldx = K, o.ldy = N, o.bias = bias;
  o.w = pack(weight, bias ? bias_name : "", N, K);
  o.gemm = gemm();
}

PackedGemm Builder::pack(const std::string& weight, const std::string& bias, int N, int K) {
  if (precision_ == Precision::kBf16 && K > kGemmBf16MaxK)
    throw std::invalid_argument("imutext: " + weight + ": K = " + std::to_string(K) +
                                " is past the bf16 GEMM's limit of " + std::to_string(kGemmBf16MaxK));
  float* dst = take(gemm_packed_floats(N, K, isa_, precision_));
  if (dst && p_) {
    // Panels are independent: packed 64 K weights at a time, each read out of the file
    // (16-bit files converted per chunk): the peak stays near the packed size.
    const int nr = gemm_nr(isa_), rows = std::max(nr, (65536 / std::max(K, 1)) / nr * nr);
    std::vector<float> ws, bs;
    for (int n0 = 0; n0 < N; n0 += rows) {
      const int n = std::min(rows, N - n0);
      const size_t at = static_cast<size_t>(n0) * K, len = static_cast<size_t>(n) * K;
      const float* b = bias.empty() ? nullptr : p_->read(bias, n0, n, bs).data();
      gemm_pack(p_->read(weight, at, len, ws).data(), b, n, K, isa_, dst + gemm_packed_floats(n0, K, isa_, precision_),
                precision_);
    }
  }
  return gemm_packed(dst, N, K, isa_, precision_);
}

void Builder::layernorm(const std::string& prefix, int in, int out, Dim rows, int dim, std::string gamma,
                        std::string beta) {
  if (gamma.empty()) gamma = prefix + ".weight";
  if (beta.empty()) beta = prefix + ".bias";
  Op& o = op(OpCode::kLayerNorm, OpKind::kNorm, Split::kRows, {in}, {out});
  o.label = prefix;
  o.in = in, o.out = out, o.M = rows, o.K = dim;
  o.c0 = constant(gamma), o.c1 = constant(beta);
  o.layernorm = layernorm_variant(isa_).run;
}

void Builder::ugsa(int qkv, int u, int out, Dim T, int c, int heads) {
  Op& o = op(OpCode::kUgsaAttention, OpKind::kAttention, Split::kRows, {qkv, u}, {out});
  o.in = qkv, o.in2 = u, o.out = out, o.M = T, o.K = c, o.heads = heads;
  o.attention = &attention_variant(isa_);
}

void Builder::window_attention(const std::string& rel_bias, int qkv, int out, int L, int D, int heads, int window,
                               int bias_window, int shift) {
  float* t = take(window_attention_table_floats(L, heads, window));
  if (t && p_) window_attention_table(p_->ptr(rel_bias), L, heads, window, bias_window, shift, t);
  Op& o = op(OpCode::kWindowAttention, OpKind::kAttention, Split::kItems, {qkv}, {out});
  o.label = rel_bias;
  o.in = qkv, o.out = out, o.M = L, o.K = D, o.heads = heads, o.window = window, o.shift = shift, o.c0 = t;
  o.attention = &attention_variant(isa_);
}

void Builder::self_attention(int qkv, int out, Dim L, int w, int heads) {
  Op& o = op(OpCode::kSelfAttention, OpKind::kAttention, Split::kRows, {qkv}, {out});
  o.row_local = false;  // every query row reads every key row
  o.in = qkv, o.out = out, o.M = L, o.keys = L, o.K = w, o.heads = heads;
  o.attention = &attention_variant(isa_);
}

void Builder::cross_attention(int q, int kv, int out, int T, Dim Nk, int C, int heads) {
  Op& o = op(OpCode::kCrossAttention, OpKind::kAttention, Split::kRows, {q, kv}, {out});
  o.row_local = false;  // every query row reads every text row
  o.in = q, o.in2 = kv, o.out = out, o.M = T, o.keys = Nk, o.K = C, o.heads = heads;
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
        (o.split == Split::kRows && o.row_local) || (o.split == Split::kGemm && M >= gemm_row_split(o.w.type));
    if (per_frame || (rows && o.M.var == Var::kNone && M > 0 && M % units == 0 && o.code != OpCode::kSensorCls))
      o.frames = T, o.units = units;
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

double Op::flops(const Vars& v) const {
  const double m = M.at(v), k = keys.at(v);
  switch (code) {
    case OpCode::kLinear: return 2 * m * N * K;
    case OpCode::kSensorCls: return 2.0 * N * K;
    case OpCode::kSensorInput: return 2 * m * Config::imu_floats() * K;  // embedding: [12] → [c] per sensor
    case OpCode::kUgsaAttention:
      return 2 * (2 * m * Config::kSensors * Config::kSensors * K);  // sensor pairs per frame
    case OpCode::kWindowAttention: return 2 * (2 * m * window * K);
    case OpCode::kSelfAttention:
    case OpCode::kCrossAttention: return 2 * (2 * m * k * K);
    default: return 0;  // element-wise work is not counted (as ONNX's FLOP counts)
  }
}

// What exec() touches per unit, by op code (the roles of in / in2 / out / aux there).
size_t Op::unit_floats(int b) const {
  if (!frames) return 0;
  constexpr size_t S = Config::kSensors, F = Config::imu_floats();
  const size_t g = static_cast<size_t>(frames / units);                                          // frames per unit
  const size_t rows = M.var == Var::kFrames ? M.per * g : static_cast<size_t>(M.fixed / units);  // rows per unit
  switch (code) {
    case OpCode::kLinear: return rows * (b == in ? ldx : ldy);
    case OpCode::kLayerNorm:
    case OpCode::kAddTable: return rows * K;
    case OpCode::kUgsaAttention: return g * (b == in ? S * 3 * K : b == in2 ? S : S * K);    // qkv, u, out
    case OpCode::kSensorInput: return g * (b == in || b == in2 ? F : b == aux ? S : S * K);  // imu, σ, u, z
    case OpCode::kPoseOutput: return g * (b == in ? K : b == out ? N * 9 : F);               // head, rotmat, σ, σ out
    default: return 0;
  }
}

double Op::weight_bytes() const {
  return code == OpCode::kLinear || code == OpCode::kSensorCls ? 4.0 * gemm_packed_floats(N, K, w.isa, w.type) : 0;
}

double Op::bytes_read(const Vars& v) const {
  const double m = M.at(v);
  switch (code) {
    case OpCode::kLinear: return weight_bytes() + 4.0 * (m * K + (epilogue == Epilogue::kBiasResidual ? m * N : 0));
    case OpCode::kLayerNorm: return 4.0 * (m * K + 2 * K);
    case OpCode::kWindowAttention: return 4.0 * (3 * m * K + heads * m * window);
    case OpCode::kUgsaAttention:
    case OpCode::kSelfAttention: return 4.0 * 3 * m * K;
    case OpCode::kCrossAttention: return 4.0 * (m * K + 2 * keys.at(v) * K);
    default: return 0;
  }
}

std::vector<GemmShape> gemm_shapes(const Plan& p, const Vars& v) {
  std::vector<GemmShape> shapes;
  for (const Op& o : p.ops) {
    if (o.kind != OpKind::kGemm || o.trace_only) continue;
    const int M = o.gemm_m(v);
    bool seen = false;
    for (const GemmShape& s : shapes) seen |= s.M == M && s.K == o.K && s.N == o.N && s.epilogue == o.epilogue;
    if (!seen) shapes.push_back({M, o.K, o.N, o.epilogue, o.bias, o.label});
  }
  return shapes;
}

size_t Plan::arena_floats() const {
  size_t n = 0;
  for (const Buffer& b : buffers) n += b.external ? 0 : round_up(b.floats);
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
    off += round_up(p.buffers[i].floats);
  }
}

// ---- ops -------------------------------------------------------------------------------
namespace {

// Thread tid's rows of an op split by rows: whole units when the op is by frames.
// `units`: the op's units in this run (fewer than o.units when a tail is restricted).
Range rows(const Op& o, int M, int tid, int nt, int units) {
  if (!o.frames) return share(M, tid, nt);
  if (o.M.var == Var::kFrames) {
    // Per-frame ops run on the run's frame count F, M.per rows each, in units of g
    // frames as every by-frames op (a stream's new frames may end in a short unit).
    const int F = M / o.M.per, g = o.frames / o.units;
    const Range u = share((F + g - 1) / g, tid, nt);
    return {std::min(u.b * g, F) * o.M.per, std::min(u.e * g, F) * o.M.per};
  }
  const int per = M / units;  // rows per unit
  const Range u = share(units, tid, nt);
  return {u.b * per, u.e * per};
}
Range rows(const Op& o, int M, int tid, int nt) { return rows(o, M, tid, nt, o.units); }

// One Linear split across the team: by rows when there are enough of them (every
// thread streams the whole panel set from L2), else by whole output panels.
void team_linear(const Op& o, const float* x, int M, float* y, int tid, int nt, int units) {
  const PackedGemm& w = o.w;
  if (M <= 0) return;
  if (nt == 1) return o.gemm(w, x, M, o.ldx, y, o.ldy, o.epilogue, 0, w.N);
  if (M >= gemm_row_split(w.type) || o.frames) {  // by-frames GEMMs always split by rows (derive_frames)
    const Range r = rows(o, M, tid, nt, units);
    if (!r.empty())
      o.gemm(w, x + static_cast<size_t>(r.b) * o.ldx, r.e - r.b, o.ldx, y + static_cast<size_t>(r.b) * o.ldy, o.ldy,
             o.epilogue, 0, w.N);
    return;
  }
  const int panels = (w.N + w.nr - 1) / w.nr;
  const Range p = share(panels, tid, nt);
  if (!p.empty()) o.gemm(w, x, M, o.ldx, y, o.ldy, o.epilogue, p.b * w.nr, std::min(p.e * w.nr, w.N));
}

void exec(const Op& o, const Run& r, int tid, int nt) {
  float* const* B = r.bufs.data();
  int M = o.M.at(r.vars);
  // A restricted tail op runs rows [row0, row0 + M): its units [tail_begin, tail_end).
  size_t row0 = 0;
  int units = o.units;
  if (o.tail_units && r.tail_end > r.tail_begin) {
    const int per = M / o.tail_units;
    row0 = static_cast<size_t>(r.tail_begin) * per;
    units = r.tail_end - r.tail_begin;
    M = units * per;
  }
  switch (o.code) {
    case OpCode::kLinear: return team_linear(o, B[o.in] + row0 * o.ldx, M, B[o.out] + row0 * o.ldy, tid, nt, units);
    case OpCode::kLayerNorm: {
      const Range s = rows(o, M, tid, nt, units);
      if (!s.empty())
        o.layernorm(B[o.in] + (row0 + s.b) * o.K, s.e - s.b, o.K, o.K, o.c0, o.c1, Config::kLayerNormEps,
                    B[o.out] + (row0 + s.b) * o.K, o.K);
      return;
    }
    case OpCode::kUgsaAttention: {
      const Range s = rows(o, M, tid, nt);
      return o.attention->ugsa(B[o.in], B[o.in2], M, o.K, o.heads, B[o.out], s.b, s.e);
    }
    case OpCode::kWindowAttention: {
      const Range s = share(o.heads * (M / o.window), tid, nt);
      return o.attention->window(B[o.in], B[o.out], M, o.K, o.heads, o.window, o.shift, o.c0, s.b, s.e);
    }
    case OpCode::kSelfAttention: {
      const Range s = rows(o, M, tid, nt);
      return o.attention->self(B[o.in], M, o.K, o.heads, false, nullptr, B[o.out], s.b, s.e);
    }
    case OpCode::kCrossAttention: {
      const Range s = rows(o, M, tid, nt);
      return o.attention->cross(B[o.in], B[o.in2], M, o.keys.at(r.vars), o.K, o.heads, nullptr, B[o.out], s.b, s.e);
    }
    case OpCode::kSensorInput: {
      // in: imu [T, 72], in2: σ [T, 72] (pre-activation in, σ out), aux: u [T, 6],
      // out: z [T·6, c]; w: sensor 0's packed E[0]ᵀ with bias e[0] + pos[0], the other
      // sensors' following it; f: σ floor.
      constexpr int F = Config::imu_floats(), S = Config::kSensors, J = Config::kSensorChannels;
      const int c = o.K;
      const Range s = rows(o, M, tid, nt);
      for (int t = s.b; t < s.e; ++t) {
        float* sg = B[o.in2] + t * F;
        o.activation->softplus_floor(sg, F, o.f);
        for (int k = 0; k < S; ++k) {
          float acc = 0.f;
          for (int j = 0; j < J; ++j) acc += sg[k * J + j];
          B[o.aux][t * S + k] = acc;
        }
      }
      if (s.e <= s.b) return;
      const size_t per = gemm_packed_floats(c, J, o.w.isa, o.w.type);
      for (int k = 0; k < S; ++k) {  // z_s = x_s·E[s] + (e[s] + pos[s]) for the range's frames
        PackedGemm wk = o.w;
        wk.data += k * per;
        o.gemm(wk, B[o.in] + s.b * F + k * J, s.e - s.b, F, B[o.out] + (s.b * S + k) * c, S * c, Epilogue::kBias, 0, c);
      }
      return;
    }
    case OpCode::kSensorCls: {
      // in: F [T, C] (T = M), aux: mean_t F [C], out: cls(mean) [C].
      if (tid != 0) return;
      const int C = o.K;
      const float* x = B[o.in];
      // t outer, so the adds run along rows (vectorised); each column's sum keeps its order
      float* mean = B[o.aux];
      std::fill_n(mean, C, 0.f);
      for (int t = 0; t < M; ++t)
        for (int i = 0; i < C; ++i) mean[i] += x[t * C + i];
      for (int i = 0; i < C; ++i) mean[i] /= M;
      return o.gemm(o.w, B[o.aux], 1, C, B[o.out], C, Epilogue::kBias, 0, o.w.N);
    }
    case OpCode::kTextInput: {
      // in: clip [n, w], out: text rows [n+1, w] (CLS first); c0: text.cls, c1: text.group [2, w].
      const WindowLabels& lb = *r.labels;
      const int w = o.K;
      const Range s = rows(o, M, tid, nt);
      for (int i = s.b; i < s.e; ++i) {
        float* row = B[o.out] + static_cast<size_t>(i) * w;
        if (i == 0) {
          std::copy_n(o.c0, w, row);
          continue;
        }
        const float* g = o.c1 + lb.group[i - 1] * w;
        std::copy_n(B[o.in] + static_cast<size_t>(i - 1) * w, w, row);
        sinusoid(lb.time[i - 1], w, row, true, o.divisors.data());
        for (int d = 0; d < w; ++d) row[d] += g[d];
      }
      return;
    }
    case OpCode::kFusionText: {
      // in: F_cls [C], in2: the text encoder's M [n+1, C] (M_0 first), out: M for the
      // fusion blocks; c0: fusion.group[1].
      const int C = o.K;
      const Range s = rows(o, M, tid, nt);
      const float* a = B[o.in];
      float* m = B[o.out];
      std::copy_n(B[o.in2] + static_cast<size_t>(s.b) * C, static_cast<size_t>(s.e - s.b) * C,
                  m + static_cast<size_t>(s.b) * C);
      for (int i = s.b; i < s.e; ++i) {
        float* row = m + static_cast<size_t>(i) * C;
        if (i == 0) {  // before M_0 gets its group
          double ab = 0, aa = 0, bb = 0;
          for (int d = 0; d < C; ++d)
            ab += double(a[d]) * row[d], aa += double(a[d]) * a[d], bb += double(row[d]) * row[d];
          r.out->sim = static_cast<float>(ab / std::sqrt(std::max(aa * bb, 1e-16)));
          r.out->has_sim = true;
        }
        for (int d = 0; d < C; ++d) row[d] += o.c0[d];
        if (i >= 1) sinusoid(r.labels->time[i - 1], C, row, true, o.divisors.data());
      }
      return;
    }
    case OpCode::kAddTable: {
      const Range s = rows(o, M, tid, nt);
      float* x = B[o.out];
      for (size_t i = static_cast<size_t>(s.b) * o.K; i < static_cast<size_t>(s.e) * o.K; ++i) x[i] += o.c0[i];
      return;
    }
    case OpCode::kPoseOutput: {
      // in: head out [T, Y], in2: σ [T, 72]; out: rotmat [T, J·9], aux: σ out [T, 72].
      const Range s = rows(o, M, tid, nt, units);
      const int Y = o.K, J = o.N;
      for (int t = static_cast<int>(row0) + s.b; t < static_cast<int>(row0) + s.e; ++t) {
        constexpr int F = Config::sigma_floats();
        std::copy_n(B[o.in2] + t * F, F, B[o.aux] + t * F);
        o.pose->rot6d(B[o.in] + t * Y, J, B[o.out] + static_cast<size_t>(t) * J * 9);
      }
      return;
    }
    case OpCode::kClipEmbed: {
      // out: x [rows, w]; c0: token_embedding, c1: positional_embedding.
      const int w = o.K;
      for (int i = tid; i < r.vars[static_cast<int>(Var::kLabels)]; i += nt)
        for (int j = 0; j < r.len[i]; ++j) {
          const float* e = o.c0 + static_cast<size_t>(r.tokens[static_cast<size_t>(i) * r.context + j]) * w;
          float* row = B[o.out] + static_cast<size_t>(r.off[i] + j) * w;
          for (int d = 0; d < w; ++d) row[d] = e[d] + o.c1[j * w + d];
        }
      return;
    }
    case OpCode::kClipAttention: {
      const int w = o.K;
      for (int i = tid; i < r.vars[static_cast<int>(Var::kLabels)]; i += nt)
        o.attention->self(B[o.in] + static_cast<size_t>(r.off[i]) * 3 * w, r.len[i], w, o.heads, /*causal=*/true,
                          nullptr, B[o.out] + static_cast<size_t>(r.off[i]) * w, 0, r.len[i]);
      return;
    }
    case OpCode::kQuickGelu: {
      const Range s = rows(o, M, tid, nt);
      if (!s.empty()) o.activation->quick_gelu(B[o.out] + static_cast<size_t>(s.b) * o.N, (s.e - s.b) * o.N);
      return;
    }
    case OpCode::kClipGather: {
      const int w = o.K;
      for (int i = tid; i < r.vars[static_cast<int>(Var::kLabels)]; i += nt)
        std::copy_n(B[o.in] + static_cast<size_t>(r.off[i] + r.len[i] - 1) * w, w,
                    B[o.out] + static_cast<size_t>(i) * w);
      return;
    }
  }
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
    const int M = o.gemm_m(v);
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
    exec(o, r, tid, nt);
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
