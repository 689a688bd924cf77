#pragma once
// The frozen CLIP text tower (SPEC §5.1) on the optimised kernels, planned by the same
// planner as the window graph (model/graph/plan.h): N labels × context tokens as one
// batch. Only positions up to each label's first EOT are computed — the causal mask
// makes the rest irrelevant to the EOT feature — and all labels' live positions are
// packed into one row set, so every Linear is one GEMM over the batch.
#include <cstdint>
#include <memory>
#include <vector>

#include "model/graph/plan.h"
#include "model/io/params.h"

namespace imutext {

// The tower's GEMMs for a batch of `rows` live positions, from its plan built without
// weights (for the kernel tests and benchmarks).
std::vector<GemmShape> clip_gemm_shapes(const Config& cfg, int rows);
// The same for the CLIP tower's ops of `code` (LayerNorm, its causal attention).
std::vector<plan::OpShape> clip_op_shapes(const Config& cfg, plan::OpCode code, int rows);

class ClipTower {
 public:
  // Prepacks the text.clip.* Linears and plans an arena for up to cfg.max_labels
  // labels. Throws Error when the model has no CLIP weights.
  explicit ClipTower(std::shared_ptr<const Model> model, int threads = 2, Isa isa = best_isa(),
                     Precision precision = Precision::kF32);
  // The same on a model the caller keeps alive for as long as the tower lives.
  explicit ClipTower(const Model& model, int threads = 2, Isa isa = best_isa(), Precision precision = Precision::kF32);
  // Runs on a team shared with its owner (a Session and its tower take turns).
  ClipTower(std::shared_ptr<const Model> model, std::shared_ptr<team::Team> team, Isa isa, Precision precision);

  // tokens: [n, context] (SOT, BPE ids, EOT, zero padding); features: [n, width].
  // Throws Error naming the label for an id outside the vocabulary, a label with no
  // EOT, or n outside [0, max_labels]. No allocation.
  void run(const int32_t* tokens, int n, float* features);

  // Rows computed by the last run, and the rows a full 77-position batch would have.
  int64_t last_rows() const { return last_rows_; }
  int64_t last_full_rows() const { return last_full_rows_; }
  size_t arena_bytes() const { return arena_.size() * sizeof(float); }
  size_t packed_bytes() const { return packed_.size() * sizeof(float); }
  const plan::Plan& plan() const { return plan_; }

 private:
  std::shared_ptr<const Model> model_;
  std::shared_ptr<team::Team> team_;
  AlignedFloats packed_, arena_;
  plan::Plan plan_;
  plan::Run run_;
  struct Buffers {  // the plan's externals
    int tokens = -1, lengths = -1, offsets = -1, features = -1;
  } bufs_;
  std::vector<int32_t> len_, off_;  // per label: live positions (EOT index + 1), first row
  int64_t last_rows_ = 0, last_full_rows_ = 0;
};

}  // namespace imutext
