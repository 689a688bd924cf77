#pragma once
// The frozen CLIP text tower (SPEC §5.1) on the optimised kernels: N labels × context
// tokens as one batch. Only positions up to each label's first EOT are computed — the
// causal mask makes the rest irrelevant to the EOT feature — and all labels' live
// positions are packed into one row set, so every Linear is one GEMM over the batch.
#include <cstdint>
#include <memory>
#include <vector>

#include "model/io/params.h"
#include "model/graph/session.h"

namespace imutext {

class ClipTower {
 public:
  // Prepacks the text.clip.* Linears and plans an arena for up to cfg.max_labels
  // labels. Throws Error when the model has no CLIP weights. `model` must outlive it.
  explicit ClipTower(const Model& model, int threads = 2, Isa isa = best_isa());

  // tokens: [n, context] (SOT, BPE ids, EOT, zero padding); features: [n, width].
  // Throws Error naming the label for an id outside the vocabulary, a label with no
  // EOT, or n outside [0, max_labels]. No allocation.
  void run(const int32_t* tokens, int n, float* features);

  // Rows computed by the last run, and the rows a full 77-position batch would have.
  int64_t last_rows() const { return last_rows_; }
  int64_t last_full_rows() const { return last_full_rows_; }
  size_t arena_bytes() const { return arena_.size() * sizeof(float); }
  size_t packed_bytes() const { return packed_.size() * sizeof(float); }

 private:
  void forward(int tid, int nt, int n, float* features);
  struct Layer {
    const float *ln1_g, *ln1_b, *ln2_g, *ln2_b;
    PackedGemm in_proj, out_proj, c_fc, c_proj;
  };
  const Model& model_;
  int threads_;
  std::vector<Layer> layers_;
  AlignedFloats packed_, arena_;
  float *x_, *n_, *qkv_, *att_, *hid_;
  std::vector<int> len_, off_;  // per label: live positions (EOT index + 1), first row
  int rows_ = 0;
  const int32_t* tokens_ = nullptr;
  int64_t last_rows_ = 0, last_full_rows_ = 0;
};

}  // namespace imutext
