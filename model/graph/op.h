#pragma once
// One op of a plan, and the table of op kinds. Everything a kind of op is — how it runs,
// its FLOPs and bytes, what one unit of frames touches, how its work is split, whether
// it may be in a tail — is one row of the table (op_table.cpp) and the functions it
// names (model/graph/ops/, one file per group, beside the kernels they call). Adding an
// op kind is an OpCode, one row and one run function; the builder call that places it
// is the spec's (window_graph.cpp, clip.cpp).
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "kernels/activation/activation.h"
#include "kernels/attention/attention.h"
#include "kernels/gemm/gemm.h"
#include "kernels/layernorm/layernorm.h"
#include "kernels/pose/pose.h"
#include "model/graph/team.h"

namespace imutext::plan {

// Row counts only known per run: an offline window's labels, the CLIP tower's rows, the
// frames the per-frame sensor encoder runs on (T for a window; a stream's new frames).
enum class Var : uint8_t { kNone, kLabels, kTextRows, kClipRows, kFrames, kCount };
using Vars = std::array<int, static_cast<int>(Var::kCount)>;
struct Dim {
  int fixed = 0;
  Var var = Var::kNone;
  int per = 1;                  // rows per unit of the var (sensor tokens: 6 per frame)
  Dim(int n = 0) : fixed(n) {}  // NOLINT: a fixed size reads as a number
  Dim(Var v, int plus = 0, int times = 1) : fixed(plus), var(v), per(times) {}
  int at(const Vars& v) const { return fixed + (var == Var::kNone ? 0 : per * v[static_cast<int>(var)]); }
};

// What kind of work an op is, for the profile.
enum class OpKind : uint8_t { kGemm, kAttention, kNorm, kElementwise, kBarrier, kCount };
const char* op_kind_name(OpKind k);

// The op kinds; each has one row in the table (op_info). Operand names per kind: ops/ops.h.
enum class OpCode : uint8_t {
  kLinear,           // y (=, GELU, +=) x·Wᵀ + b
  kLayerNorm,        // y = LN(x)
  kUgsaAttention,    // §3.4
  kWindowAttention,  // §4, §6 (bias + shift mask table)
  kSelfAttention,    // §5 text blocks (no mask)
  kCrossAttention,   // §6
  kSensorSigma,      // §3.1 σ = softplus(·) + floor in place, u_k = Σσ
  kMeanRows,         // the mean of M rows, thread 0 (the sensor CLS's input)
  kTextInput,        // §5 CLS | clip + sinusoid + group, by rows
  kFusionText,       // §6 sim = cos(F_cls, M_0) (row 0's thread), then M += group + sinusoid, by rows
  kAddTable,         // x[t] += table[t] by rows
  kPoseOutput,       // §7 σ out, 6D → rotation matrices
  kClipEmbed,        // §5.1 token + position embedding of the live positions
  kClipAttention,    // §5.1 causal self-attention per label
  kQuickGelu,        // in place, by rows
  kClipGather,       // §5.1 the EOT row of each label
  kCount
};

// How an op's work is shared by the team.
enum class Split : uint8_t {
  kGemm,     // by rows when M ≥ gemm_row_split(type), else by output panels (team_linear)
  kRows,     // contiguous rows (whole units of frames when Op::frames is set)
  kItems,    // contiguous work items (window attention: window × head)
  kThread0,  // thread 0 alone
  kLabels,   // label i on thread i mod nt
};

// A GEMM with at least this many rows is split by rows, else by output panels. By rows,
// every thread streams all the weights but reads only its own rows of x, which the
// previous row-split op left in its cache; by panels each thread streams its own
// weights once but reads every row of x, half of them from the other core. The two
// thresholds are the fastest measured (bf16 and int8 weights are half and a quarter of
// the bytes, so rows pay from fewer of them; int8 also quantizes only its own rows):
// bench/RESULTS.md, "Row split from M = 40 (float32) and M = 20" and "int8 mode".
constexpr int gemm_row_split(GemmType type) { return type == GemmType::kF32 ? 40 : 20; }

struct Trace {
  std::string name;
  int buf;
  std::vector<Dim> shape;
};

struct Op {
  OpCode code;
  OpKind kind;        // from the table
  Split split;        // from the table
  std::string label;  // "htt.stages.1.blocks.0.mlp.fc1": the weights' prefix, for profiles
  // Buffer ids by the kind's operand names (ops/ops.h: LinearIo::x, SigmaIo::u, …).
  std::array<int, 5> io{-1, -1, -1, -1, -1};
  std::vector<int> reads, writes;  // buffers, for the barrier derivation
  Dim M;                           // rows: GEMM M, LayerNorm rows, attention queries, element-wise frames
  Dim keys;                        // attention keys (cross-attention: the text rows)
  int K = 0, N = 0, ldx = 0, ldy = 0;
  size_t x_off = 0, y_off = 0;  // Linear: x and y start this many floats into their buffers
  // Kernels, resolved once for the plan's ISA.
  PackedGemm w;
  GemmFn gemm = nullptr;
  Epilogue epilogue = Epilogue::kBias;
  bool bias = true;  // the Linear has a bias (else zeros at the panel heads)
  LayerNormFn layernorm = nullptr;
  const AttentionVariant* attention = nullptr;
  const ActivationVariant* activation = nullptr;
  const PoseVariant* pose = nullptr;
  // Constant tables by the kind's names (ops/ops.h: LayerNormC::gamma, …), in the packed buffer.
  std::array<const float*, 2> c{nullptr, nullptr};
  int heads = 0, window = 0, shift = 0;
  float f = 0.f;
  std::vector<double> divisors;  // the op's sinusoid_divisors (§5 text.in, §6 fusion.text_in)
  bool trace_only = false;       // runs only when tracing (the online sensor CLS)
  // > 0: a tail op (Builder::tail), its M rows in tail_units equal runs, of which a run
  // may compute only some (Run::tail_begin/end).
  int tail_units = 0;
  // Derived: the op's M rows cover the window's `frames` frames in `units` equal runs
  // (Builder::frames) and are split by whole units, so every such op gives a thread the
  // same frames and two in a row need no barrier.
  int frames = 0, units = 0;
  bool barrier_after = false;  // derived: the next op touches what another thread wrote
  std::vector<Trace> traces;

  double flops(const Vars& v) const;       // multiply-adds × 2
  double bytes_read(const Vars& v) const;  // weights + input activations
  double weight_bytes() const;             // packed panels (GEMMs)
  bool row_local() const;                  // touches only its own rows of every buffer
  // By-frames ops: the floats of buffer `buf` that one unit's work reads or writes (its
  // layout of the buffer: unit u owns [u·w, (u+1)·w)); 0 when unknown.
  size_t unit_floats(int buf) const;
};

// Per-run bindings of a plan: its buffers (the caller's inputs and outputs are external
// buffers, so the plan knows no caller's types; an op reads an int32 external, such as
// label groups or CLIP tokens, as int32) and its row counts.
struct Run {
  std::vector<float*> bufs;  // by buffer id: arena slots, then externals
  Vars vars{};
  // tail_end > tail_begin: the tail ops (Op::tail_units) compute only the rows of units
  // [tail_begin, tail_end); the other rows of their outputs are left as they were.
  int tail_begin = 0, tail_end = 0;
};

// What one thread's call of an op's run function gets: the run's buffers and bindings,
// the op's rows this run (M; a restricted tail: rows [row0, row0 + M) in `units` units).
struct OpArgs {
  float* const* B;
  const Run& r;
  int M;
  size_t row0;
  int units;
  int tid, nt;
  // Profiling on thread 0 (else null): an int8 Linear adds the time of its activation
  // quantization here, timed apart from its GEMM (the same bits either way).
  double* quant_ms = nullptr;
  float* buf(int id) const { return B[id]; }
  const int32_t* ints(int id) const { return reinterpret_cast<const int32_t*>(B[id]); }  // an int32 external
};

// One row of the op table.
struct OpInfo {
  const char* name;
  OpKind kind;
  Split split;
  bool row_local;  // kRows: touches only its own rows of every buffer (not attention over rows)
  bool tail_ok;    // may be a tail op (row-local by units, Builder::tail)
  void (*run)(const Op&, const OpArgs&);
  double (*flops)(const Op&, const Vars&);  // nullptr: not counted (element-wise, as ONNX's counts)
  double (*bytes)(const Op&, const Vars&);  // weights and activations read; nullptr: not counted
  // By-frames ops: floats of `buf` per unit of `rows` rows and `g` frames; nullptr: unknown.
  size_t (*unit_floats)(const Op&, int buf, size_t rows, size_t g);
};
const OpInfo& op_info(OpCode code);

// Thread tid's rows of an op split by rows: whole units when the op is by frames.
// `units`: the op's units in this run (fewer than o.units when a tail is restricted).
team::Range op_rows(const Op& o, int M, int tid, int nt, int units);
inline team::Range op_rows(const Op& o, int M, int tid, int nt) { return op_rows(o, M, tid, nt, o.units); }

}  // namespace imutext::plan
