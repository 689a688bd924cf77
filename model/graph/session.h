#pragma once
// The fixed-shape graph: load → plan → run.
//
// CompiledModel is the plan's shared, read-only half: the window graph as a list of
// ops (model/graph/plan.h) with every Linear prepacked into GEMM panels, every
// window-attention bias and shift mask combined into one table, constant additive
// tables folded, and one kernel variant per op for the model's ISA. Many Sessions may
// share one CompiledModel. A Session owns one arena with every activation at an offset
// computed once; run() allocates nothing and runs the plan on the session's thread team.
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "kernels/common/cpu.h"
#include "model/graph/plan.h"
#include "model/graph/window.h"
#include "model/graph/window_graph.h"
#include "model/io/params.h"

namespace imutext {

struct CompileOptions {
  Isa isa = best_isa();                   // every kernel family of the model runs this ISA's variants
  Precision precision = Precision::kF32;  // SPEC §10: every Linear in float32 or bf16
};

class CompiledModel {
 public:
  // Plans and packs `model` for opt.isa and opt.precision. Throws Error when the config
  // exceeds the fast kernels' limits (check_fast_engine_limits), std::invalid_argument
  // when the machine cannot run opt.isa, or has no GEMM for opt.precision on it (bf16
  // on AVX2: no such variant; never a silent float32).
  static std::shared_ptr<const CompiledModel> compile(std::shared_ptr<const Model> model, CompileOptions opt = {});
  // The same on a model the caller keeps alive for as long as the compiled model lives.
  static std::shared_ptr<const CompiledModel> compile(const Model& model, Isa isa = best_isa(),
                                                      Precision precision = Precision::kF32);

  const Model& model() const { return *model_; }
  std::shared_ptr<const Model> model_ptr() const { return model_; }
  const Config& config() const { return model_->config; }
  Isa isa() const { return plan_.isa; }
  Precision precision() const { return plan_.precision; }
  size_t packed_bytes() const { return packed_.size() * sizeof(float); }
  // Multiply-adds ×2 of one window (online; offline with n_labels labels), summed over
  // the plan's ops.
  double window_flops(int n_labels) const;
  const plan::Plan& plan() const { return plan_; }
  const WindowBuffers& buffers() const { return bufs_; }
  // The run-time row counts of one window of `cfg`: T frames, n_labels labels.
  static plan::Vars vars(const Config& cfg, int n_labels);

 private:
  CompiledModel() = default;
  std::shared_ptr<const Model> model_;
  AlignedFloats packed_;  // every packed panel, table and folded constant
  plan::Plan plan_;
  WindowBuffers bufs_;
};

// The model's GEMMs (M, K, N, epilogue) in graph order, each shape once, from the plan
// of `cfg` built without weights: what the kernel tests and benchmarks run.
std::vector<GemmShape> window_gemm_shapes(const Config& cfg, int n_labels = 0);
// The same for the ops of `code` (LayerNorm, the attentions).
std::vector<plan::OpShape> window_op_shapes(const Config& cfg, plan::OpCode code, int n_labels = 0);

struct SessionOptions {
  int threads = 2;
  bool profile = false;  // per-op timing (a clock read per op and barrier)
  // How long a thread waiting at a barrier, or for the next window, spins before it
  // sleeps (model/graph/team.h): long enough for a window's waits on idle cores, short
  // enough that a wait for a descheduled thread gives its core away.
  int spin_us = team::kDefaultSpinUs;
  // Time windows on all threads and on the calling thread alone, and run the faster by
  // the mean of the last windows (trying the other every team::kProbeRuns windows, and
  // at once when the current mode's windows have a tail; team.h): same bits either way; on shared
  // cores, where another process may hold one, one thread is often faster than two.
  bool adapt_threads = true;
  // Offline models with CLIP weights: the session's own tower, for run() with token-id
  // labels. false: none (its packed weights and worst-case arena, ~100 MB in base, are
  // not made); run() then takes CLIP features only, as for a bank-only model.
  bool clip_tower = true;
  // Offline models: a window whose labels' CLIP features, times and groups are bitwise
  // those of the session's previous window skips the text encoder (SPEC §5 is a
  // function of them alone) and reuses its M: the same bits, a third of a base offline
  // window's time with 8 labels (bench/RESULTS.md; a sequence label spans every full
  // window alike, time 40). Not while profiling or tracing, which report every op.
  bool reuse_text = true;
};

using OpKind = plan::OpKind;
using plan::op_kind_name;
using SessionProfile = plan::Profile;

class ClipTower;

class Session {
 public:
  Session(std::shared_ptr<const CompiledModel> cm, SessionOptions opt = {});
  ~Session();
  Session(Session&&) noexcept;

  // imu: [T, 6, 12] normalised (SPEC §1). labels: offline models only; CLIP features
  // from a bank in labels->clip, or token ids alone, run through the session's CLIP
  // tower. Returns outputs owned by the session, valid until the next run().
  const WindowOutputs& run(const float* imu, const WindowLabels* labels = nullptr);

  // A window in two parts, for streaming (model/drivers/stream.h). SPEC §3 is per frame
  // and every kernel of it computes a row the same bits whatever rows come with it, so
  // each frame's sensor encoder output need be computed only once:
  //  - encode_frames runs the sensor encoder (the plan's ops [0, sensor_ops)) alone on
  //    `frames` ≤ T normalised frames imu [frames, 6, 12] and returns their rows:
  //    sensor.out [frames, C] and σ [frames, 72], valid until the next call;
  //  - window_rows() is where the rest of the window reads them: the caller writes the
  //    window's T rows there (the same buffers: copy encode_frames' rows out first);
  //  - run_encoded runs the rest (SPEC §4–§7) on them. Online models only. Given
  //    `first` and `count`, only window frames [first, first + count) of the outputs
  //    are due (a stream hop emits 5): the plan's tail computes only the units holding
  //    them (Builder::tail) and only they are checked; the other rows are stale.
  // Together they give what run() gives on the same window, bit for bit, and allocate
  // nothing.
  struct SensorRows {
    float* out;    // sensor.out rows, C floats each
    float* sigma;  // σ rows, 72 floats each
  };
  SensorRows encode_frames(const float* imu, int frames);
  SensorRows window_rows();
  const WindowOutputs& run_encoded(int first = 0, int count = -1);

  size_t arena_bytes() const { return arena_.size() * sizeof(float); }
  int threads() const { return opt_.threads; }
  int spin_us() const { return opt_.spin_us; }
  // The team that runs the windows: how many threads it runs on now (adaptive mode),
  // how many windows ran solo, how often a waiter slept.
  const team::Team& team() const { return *team_; }
  const SessionProfile& profile() const { return profile_; }
  // Windows that reused the previous window's text encoder output (reuse_text).
  int64_t text_reuses() const { return text_reuses_; }
  const CompiledModel& compiled() const { return *cm_; }
  // Reports every named intermediate of SPEC §9 during run() (for `imutext validate
  // --engine fast`); an empty function turns it off. Tracing allocates.
  void set_trace(TraceFn trace) { trace_ = std::move(trace); }

 private:
  std::shared_ptr<const CompiledModel> cm_;
  SessionOptions opt_;
  std::shared_ptr<team::Team> team_;  // shared with the CLIP tower
  AlignedFloats arena_;
  plan::Run run_;
  WindowOutputs out_;
  SessionProfile profile_;
  TraceFn trace_;
  std::unique_ptr<ClipTower> tower_;  // offline models with CLIP weights
  std::vector<float> clip_;           // [max_labels, width] tower output
  // The text inputs of the window whose M is in the text_out buffer (n < 0: none).
  struct TextKey {
    int n = -1;
    std::vector<float> clip, time;  // capacity for max_labels, reserved at construction
    std::vector<int32_t> group;
  } text_key_;
  int64_t text_reuses_ = 0;
  bool same_text(const WindowLabels& lb, const float* clip) const;
};

}  // namespace imutext
