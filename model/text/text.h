#pragma once
// Text as a first-class input (SPEC §5): label texts → CLIP features through a label
// bank, an in-process cache, or the tokenizer and the CLIP tower, whichever has them;
// and label files as users have them.
#include <cstdint>
#include <list>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "model/graph/clip.h"
#include "model/text/bank.h"
#include "model/text/tokenizer.h"

namespace imutext {

// A label of a sequence (SPEC §5). Spans are [start, end) in frames; span_frames()
// converts seconds. Two labels have "equal text" when their `text` is equal, or, when
// both texts are empty, when their token ids are equal (a tokenizer is deterministic).
struct SequenceLabel {
  std::string text;
  int group = 0;          // 0 = sequence label, 1 = frame label
  bool has_span = false;  // frame labels need one; sequence labels without span cover [0, n)
  int64_t start = 0, end = 0;
  std::vector<int32_t> tokens;  // [context], or empty when `clip` is given
  std::vector<float> clip;      // [width] (from a bank), or empty
};

// [floor(start_s·60 + 0.5), floor(end_s·60 + 0.5)); false when empty after rounding
// (SPEC §5: the label is then dropped with a warning, the caller's to print).
bool span_frames(double start_s, double end_s, int64_t& start, int64_t& end);

// Resolves label texts to CLIP features: the bank entry when the text is in the bank
// (exact match), else the cache, else one CLIP-tower batch for all the misses of a
// call. The result is the same whichever path gives it (the bank holds the tower's
// own output). Cache policy: least recently used, at most `cache_capacity` texts;
// inserting allocates (a label's tower runs once, not per window).
class LabelEncoder {
 public:
  // tokenizer and bank may be null; a text found in neither needs both a tokenizer and
  // CLIP weights in the model, else encode() throws naming the text.
  LabelEncoder(const Model& model, const ClipTokenizer* tokenizer, const LabelBank* bank, int threads = 2,
               size_t cache_capacity = 1024);

  // out: [texts.size(), width].
  void encode(std::span<const std::string> texts, float* out);

  struct Stats {
    int64_t bank_hits = 0, cache_hits = 0, tower_labels = 0;
  };
  const Stats& stats() const { return stats_; }
  size_t cache_size() const { return lru_.size(); }

 private:
  const Model& model_;
  const ClipTokenizer* tokenizer_;
  const LabelBank* bank_;
  std::unique_ptr<ClipTower> tower_;  // built at the first miss: a bank-only run packs no tower
  int threads_;
  size_t capacity_;
  std::list<std::pair<std::string, std::vector<float>>> lru_;  // front = most recent
  std::unordered_map<std::string, decltype(lru_)::iterator> index_;
  Stats stats_;
};

// Gives every label with neither token ids nor CLIP features (a text alone) its CLIP
// feature through one LabelEncoder (bank first, then tokenizer + tower; each text once).
// What the CLI, the C API and the Python module do with texts. Returns the encoder's
// counts.
LabelEncoder::Stats resolve_label_texts(const Model& model, std::vector<SequenceLabel>& labels,
                                        const ClipTokenizer* tokenizer, const LabelBank* bank, int threads = 2);

// A labels file as users have them (JSON), either
//   a list: [{"text": "walk", "group": "frame" | "sequence" | 1 | 0,
//             "start_s": 1.5, "end_s": 3.0   (seconds)  or  "start": 90, "end": 180 (frames),
//             "tokens": [49406, …, 49407]}, …]
//   (spans optional for sequence labels; "tokens" optional, padded to `context`), or
//   a BABEL annotation object: {"seq_ann": {"labels": [{"raw_label": …}]},
//   "frame_ann": {"labels": [{"raw_label": …, "start_t": s, "end_t": s}]}}.
// Spans in seconds become frames by SPEC §5 rounding; a frame label whose span is
// empty after rounding is dropped and named in `warnings`. Throws Error naming the
// file and the entry on anything malformed.
// Spans are bounded: frames ≤ 1e9, seconds ≤ 1e9/60 (beyond that the rounding to
// int64 frames would overflow).
std::vector<SequenceLabel> read_labels_json(const std::string& path, std::vector<std::string>* warnings,
                                            int context = 77);
// The same on the file's text; `source` names it in errors.
std::vector<SequenceLabel> parse_labels_json(std::string_view text, const std::string& source,
                                             std::vector<std::string>* warnings, int context = 77);

}  // namespace imutext
