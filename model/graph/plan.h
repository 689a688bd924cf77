#pragma once
// The graph as data (ggml's graph, XNNPACK's runtime): an ordered list of ops, each
// with its kernel variant resolved once for the model's ISA, its packed weights, the
// arena buffers it reads and writes, its shape, its thread split, its SPEC §9 trace
// names, and its FLOPs and bytes. Built by code that reads like the SPEC (one call
// per op, in order: model/graph/window_graph.cpp, model/graph/clip.cpp); run by one
// loop (run_plan) inside one run of a thread team (model/graph/team.h). Barriers are derived from the buffers the
// ops touch, never placed by hand; profiling, tracing and FLOP counts are each written
// once, here, from the plan.
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "kernels/common/aligned.h"
#include "kernels/common/cpu.h"
#include "model/graph/op.h"
#include "model/graph/team.h"
#include "model/graph/trace.h"
#include "model/io/params.h"

namespace imutext {

// SPEC §10 and §11: the precision every Linear runs in, i.e. the GEMM type its weights
// are packed for (float32; bf16 weights and activations with float32 accumulation; int8
// weights per channel and activations per row with int32 sums). Everything else
// (LayerNorm, attention, softmax, σ, pose, the sensor embedding E) stays float32.
// Its names ("fp32", "bf16", "int8") and parser: kernels/common/names.h.
using Precision = GemmType;
// The precisions the graph runs, which every parser of a user's precision accepts (the
// CLI, Python, a golden's metadata: parse_precision(s, what, kGraphPrecisions)).
inline constexpr Precision kGraphPrecisions[] = {Precision::kF32, Precision::kBf16, Precision::kInt8};

namespace plan {

struct Buffer {
  std::string name;
  size_t floats = 0;      // 0 for external buffers
  bool external = false;  // bound per run (the input window, outputs, CLIP features)
};

struct Plan {
  Isa isa = Isa::kScalar;
  Precision precision = Precision::kF32;
  int units = 0;  // Builder::frames: the window's units
  std::vector<Buffer> buffers;
  std::vector<Op> ops;
  size_t arena_floats() const;
  int barriers() const;
  double flops(const Vars& v) const;
};

// One GEMM shape of a plan (tests and benchmarks run the model's shapes).
struct GemmShape {
  int M, K, N;
  Epilogue epilogue;
  bool bias;          // false for the merge reductions
  double flops;       // the op's (Op::flops: 2·M·N·K)
  std::string label;  // the first Linear with this shape
};
// The plan's GEMMs at `v`, in order, each (M, K, N, epilogue) once; trace-only ops left out.
std::vector<GemmShape> gemm_shapes(const Plan& p, const Vars& v);

// Any op's shape at `v` (what the kernel tests and benchmarks of LayerNorm and attention
// run): its code, rows, widths, keys, heads, window and shift, and its FLOPs.
struct OpShape {
  OpCode code;
  int M, K, N, keys, heads, window, shift;
  double flops;
  std::string label;  // the first op with this shape
};
// The plan's ops of `code` at `v`, in order, each shape once; trace-only ops left out.
std::vector<OpShape> op_shapes(const Plan& p, const Vars& v, OpCode code);

// Builds a plan: one call per op, in graph order. The spec function is run twice
// (count, then fill) so that every packed panel and table lands in one buffer sized
// exactly; with params == nullptr nothing is packed (a shapes-only plan, for tests
// and benchmarks that want the model's GEMM shapes from a Config alone).
class Builder {
 public:
  Builder(const Params* params, Isa isa, Precision precision)
      : p_(params), isa_(isa), precision_(precision), gemm_isa_(gemm_isa_for(isa, precision)) {}
  // The window's frame count T and its split into `units` equal runs of frames: ops
  // whose rows are whole units (row-local, a multiple of `units` rows, each row a run of
  // consecutive frames) are split by units, which lets the barrier derivation chain
  // them (SPEC §3's sensor encoder and every [T, C] op are per frame; an HTT stage's
  // tokens are runs of 2^s frames, so its last stage's tokens are the window's units).
  void frames(int T, int units) { frames_ = T, units_ = units; }
  // Ops [first, end) are the tail: row-local to the end of the plan (Linear, LayerNorm,
  // pose output; trace-only ops aside), each op's rows whole units, after a barrier, so
  // a run that needs only some frames (a stream hop emits 5 of 80) may compute only
  // their units (Run::tail_begin/end) and get those rows' bits. Throws std::logic_error
  // for an op that is not row-local.
  void tail(size_t first);

  int buffer(const std::string& name, size_t floats);
  int external(const std::string& name);
  // A parameter, read while building (to fold into a table); an op keeps none of these.
  const float* param(const std::string& name) const { return p_ ? p_->ptr(name) : nullptr; }
  // Storage in the packed buffer (nullptr in the counting pass or shapes-only).
  float* take(size_t floats);
  // A parameter an op runs from, copied into the packed buffer (nullptr as take): the
  // plan holds no pointer into the weights, whose file pages build() releases.
  const float* constant(const std::string& name);

  void linear(const std::string& prefix, int in, int out, Dim M, int K, int N, Epilogue e, bool bias = true,
              std::string weight = "", std::string bias_name = "");
  // Packs an [N, K] weight (and bias, unless empty) into the packed buffer for the
  // plan's ISA and precision: what every GEMM op holds.
  PackedGemm pack(const std::string& weight, const std::string& bias, int N, int K);
  // The GEMM every Linear of the plan runs (its precision, on gemm_isa()).
  GemmFn gemm() const { return gemm_variant(gemm_isa_, precision_).run; }
  // The ISA the Linears' GEMMs run as: the plan's, or a narrower one that has the
  // precision's kernels (gemm_isa_for: int8 on AVX-512 without VNNI runs as AVX2).
  Isa gemm_isa() const { return gemm_isa_; }
  void layernorm(const std::string& prefix, int in, int out, Dim rows, int dim, std::string gamma = "",
                 std::string beta = "");
  void ugsa(int qkv, int u, int out, Dim T, int c, int heads);
  void window_attention(const std::string& rel_bias, int qkv, int out, int L, int D, int heads, int window,
                        int bias_window, int shift);
  void self_attention(int qkv, int out, Dim L, int w, int heads);
  void cross_attention(int q, int kv, int out, int T, Dim Nk, int C, int heads);
  // Any op: its code (kind and split come from the op table), buffers read and written.
  Op& op(OpCode code, std::vector<int> reads, std::vector<int> writes);
  // A Linear on given packed weights (not a parameter's): x and y at offsets into their
  // buffers with their own strides (the sensor embedding's per-sensor GEMMs).
  void linear_packed(const std::string& label, PackedGemm w, GemmFn gemm, int in, size_t x_off, int ldx, int out,
                     size_t y_off, int ldy, Dim M, Epilogue e);
  void trace(const std::string& name, int buf, std::vector<Dim> shape);
  Op& last() { return plan_.ops.back(); }
  size_t ops() const { return plan_.ops.size(); }  // ops added so far: where a section ends

  Isa isa() const { return isa_; }
  Precision precision() const { return precision_; }
  const ActivationVariant& activation() const { return activation_variant(isa_); }
  const PoseVariant& pose() const { return pose_variant(isa_); }

 private:
  friend Plan build(const Params*, Isa, Precision, AlignedFloats&, const std::function<void(Builder&)>&);
  const Params* p_;
  Isa isa_;
  Precision precision_;
  Isa gemm_isa_;
  int frames_ = 0, units_ = 0;
  float* base_ = nullptr;
  size_t off_ = 0;
  Plan plan_;
};

// Runs `spec` (count pass, then fill pass), packs into `packed`, derives the barriers,
// and releases the weights file's pages (Params::release_all): the plan runs from
// `packed` alone.
// Throws std::invalid_argument when no GEMM variant runs `precision` on `isa` here.
Plan build(const Params* params, Isa isa, Precision precision, AlignedFloats& packed,
           const std::function<void(Builder&)>& spec);

// Milliseconds per op kind and per op summed over `windows` runs (thread 0's view),
// every thread's barrier wait after each op, and the GEMM share split by shape (M×K→N,
// in the order the graph first runs them).
struct Profile {
  std::array<double, static_cast<int>(OpKind::kCount)> ms{};
  std::vector<double> op_ms;     // by op index, sized when profiling is turned on
  std::vector<double> wait_ms;   // [threads][ops]: thread t's wait at the barrier after op i
  std::vector<double> quant_ms;  // by op index: thread 0's int8 activation quantization, inside op_ms
  int threads = 1;
  long windows = 0;
  double wait(int tid, size_t op) const { return wait_ms[static_cast<size_t>(tid) * op_ms.size() + op]; }
  struct Gemm {
    int M, K, N;
    double ms;
    long calls;
  };
  std::vector<Gemm> gemms;  // capacity reserved: running does not allocate
  void reset(const Plan& p, int threads);
};

// Lays out the plan's arena buffers in `arena` (one allocation) and fills run.bufs for
// them; externals are left null for the caller to bind.
void plan_arena(const Plan& p, AlignedFloats& arena, Run& run);

// The run loop: every op in order on the team's threads (one Team::run), a barrier
// where the plan says, tracing and profiling when asked. No allocation unless tracing.
void run_plan(const Plan& p, const Run& run, team::Team& team, Profile* profile, const TraceFn* trace);
// The same for ops [begin, end) alone: a section of the plan whose inputs the caller has
// put in place (a stream's sensor encoder on its new frames, then the rest of the window).
// Not counted as a window in the profile.
void run_plan_ops(const Plan& p, const Run& run, size_t begin, size_t end, team::Team& team, Profile* profile,
                  const TraceFn* trace);

}  // namespace plan

using plan::GemmShape;

}  // namespace imutext
