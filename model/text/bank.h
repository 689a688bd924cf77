#pragma once
// Label banks (SPEC §5): precomputed frozen-CLIP features by label text, so an
// offline model can skip the CLIP tower for known labels.
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "model/io/params.h"

namespace imutext {

class LabelBank {
 public:
  // Reads `bank.features [K, w]` and the "imutext.bank_labels" JSON array of K
  // strings. Checks the format version, K against the label count, w against the
  // model's text width, unique labels, and — when the bank carries
  // "imutext.clip_digest" — that it equals the model's CLIP digest (a bank made for
  // other CLIP weights would give silently wrong features). Throws Error naming the
  // file and the problem.
  static LabelBank load(const std::string& path, const Model& model);
  // The same checks on an opened file (SafeTensors::from_bytes in the fuzzer).
  static LabelBank from_file(const SafeTensors& file, const Model& model);

  // The feature row of `text` (exact match), or an empty span when absent.
  std::span<const float> find(std::string_view text) const;
  size_t size() const { return labels_.size(); }
  int width() const { return width_; }
  const std::vector<std::string>& labels() const { return labels_; }

 private:
  std::vector<std::string> labels_;
  std::unordered_map<std::string, size_t> index_;
  std::vector<float> features_;
  int width_ = 0;
};

}  // namespace imutext
