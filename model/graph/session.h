#pragma once
// The fixed-shape graph: load → plan → run.
//
// CompiledModel is the plan's shared, read-only half: every Linear prepacked into GEMM
// panels, every window-attention bias and shift mask combined into one table, constant
// additive tables (embedding bias + position, fusion sinusoid + group) folded. Many
// Sessions may share one CompiledModel. A Session owns one arena with every activation
// at an offset computed once; run() allocates nothing and executes the whole window in
// one OpenMP parallel region, each op split statically across the threads, with a
// barrier only where an op reads what the previous one wrote.
#include <array>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "kernels/common/cpu.h"
#include "kernels/gemm/gemm.h"
#include "model/io/params.h"
#include "model/graph/plain_graph.h"

namespace imutext {

// 64-byte aligned float storage, allocated once.
class AlignedFloats {
 public:
  AlignedFloats() = default;
  explicit AlignedFloats(size_t n);
  AlignedFloats(AlignedFloats&&) noexcept = default;
  AlignedFloats& operator=(AlignedFloats&&) noexcept = default;
  float* data() { return p_.get(); }
  const float* data() const { return p_.get(); }
  size_t size() const { return n_; }

 private:
  struct Free {
    void operator()(float* p) const;
  };
  std::unique_ptr<float, Free> p_;
  size_t n_ = 0;
};

// The fast engine's attention kernels keep keys and logits in fixed stack buffers
// (kernels/attention.h: window ≤ 64, keys ≤ 128, head width ≤ 128, UGSA head width
// ≤ 64). A config within Config's own limits may still exceed these; this throws
// Error naming the file, the config key and the limit (the plain engine has no such
// bounds). Called by CompiledModel::compile and ClipTower.
void check_fast_engine_limits(const Config& cfg, const std::string& source);

class CompiledModel {
 public:
  static std::shared_ptr<const CompiledModel> compile(const Model& model, Isa isa = best_isa());

  const Model& model() const { return model_; }
  const Config& config() const { return model_.config; }
  Isa isa() const { return isa_; }
  size_t packed_bytes() const { return packed_.size() * sizeof(float); }
  // Multiply-adds ×2 of one window (online; offline with n_labels bank labels),
  // counted from the config.
  double window_flops(int n_labels) const;

  // -- the plan, read by Session ------------------------------------------------------
  struct Linear {
    PackedGemm w;
  };
  struct Norm {
    const float* g;
    const float* b;
    int dim;
  };
  struct Block {  // pre-LN transformer block (sensor, HTT, text, fusion)
    Norm norm1, norm2, norm_text, norm3;
    Linear qkv, proj, fc1, fc2;
    Linear xq, xkv, xproj;    // fusion cross-attention
    const float* table = nullptr;  // window attention bias + mask
    int shift = 0;
  };
  struct Stage {
    int L, D, heads, window;
    std::vector<Block> blocks;
    Norm merge_norm{};
    Linear merge{};
  };
  Linear unc_fc1, unc_fc2, restore, cls, head_fc1, head_fc2, text_proj;
  const float* embed_w = nullptr;    // [6, 12, c]
  const float* embed_add = nullptr;  // [6, c]: embed.bias + pos
  std::vector<Block> sensor_blocks, text_blocks, fusion_blocks;
  Norm sensor_norm{}, htt_norm{}, text_norm{};
  std::vector<Stage> stages;
  const float* fusion_add = nullptr;  // [T, C]: sinusoid_C(t) + fusion.group[0]
  const float* fusion_group1 = nullptr;
  const float* text_cls = nullptr;
  const float* text_group = nullptr;

 private:
  CompiledModel(const Model& m, Isa isa) : model_(m), isa_(isa) {}
  const Model& model_;
  Isa isa_;
  AlignedFloats packed_;  // every packed panel, table and folded constant
};

struct SessionOptions {
  int threads = 2;
  bool profile = false;  // per-op-kind timing on thread 0 (a clock read per op)
};

enum class OpKind { kGemm, kAttention, kNorm, kElementwise, kBarrier, kCount };
inline const char* op_kind_name(OpKind k) {
  constexpr const char* names[] = {"gemm", "attention", "layernorm", "element-wise", "barrier wait"};
  return names[static_cast<int>(k)];
}
// Milliseconds per op kind summed over `windows` runs (thread 0's view), and the GEMM
// share split by shape (M×K→N, in the order the graph first runs them): what each
// Linear achieves inside the graph, next to the isolated hot/cold benchmarks.
struct SessionProfile {
  std::array<double, static_cast<int>(OpKind::kCount)> ms{};
  long windows = 0;
  struct Gemm {
    int M, K, N;
    double ms;
    long calls;
  };
  std::vector<Gemm> gemms;  // capacity reserved at construction: run() does not allocate
};

class ClipTower;

class Session {
 public:
  // The Model behind `cm` must outlive the session.
  Session(std::shared_ptr<const CompiledModel> cm, SessionOptions opt = {});
  ~Session();
  Session(Session&&) noexcept;

  // imu: [T, 6, 12] normalised (SPEC §1). labels: offline models only; CLIP features
  // from a bank in labels->clip, or token ids alone, run through the session's CLIP
  // tower. Returns outputs owned by the session, valid until the next run().
  const WindowOutputs& run(const float* imu, const WindowLabels* labels = nullptr);

  size_t arena_bytes() const { return arena_.size() * sizeof(float); }
  int threads() const { return opt_.threads; }
  const SessionProfile& profile() const { return profile_; }
  // Reports every named intermediate of SPEC §9 during run() (for `imutext validate
  // --engine fast`); an empty function turns it off. Tracing allocates.
  void set_trace(TraceFn trace) { trace_ = std::move(trace); }

 private:
  void forward(int tid, int nt, const float* imu, const WindowLabels* labels, const float* clip);
  std::shared_ptr<const CompiledModel> cm_;
  SessionOptions opt_;
  AlignedFloats arena_;
  // Offsets into the arena (floats), fixed at construction.
  float *x_, *n_, *qkv_, *att_, *hid_, *sigma_, *u_, *kv_, *m_, *mt_, *tx_, *tn_, *tqkv_, *tatt_,
      *thid_, *mean_, *cls_;
  WindowOutputs out_;
  SessionProfile profile_;
  TraceFn trace_;
  std::unique_ptr<ClipTower> tower_;  // offline models with CLIP weights
  std::vector<float> clip_;           // [max_labels, width] tower output
};

}  // namespace imutext
