#pragma once
// Sequences of any length (SPEC §8), and SPEC §5 label selection. The window runner is
// a parameter, so the same drivers serve the plain engine and the optimised session.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "model/graph/plain_graph.h"
#include "model/graph/session.h"
#include "model/io/safetensors.h"
#include "model/text/text.h"

namespace imutext {

class ClipTower;  // model/graph/clip.h

// Runs one normalised T-frame window ([T, 6, 12]) and returns its outputs.
using WindowRunner = std::function<WindowOutputs(const float* imu)>;
// The same for offline models: labels selected for the window, CLIP features filled in.
using LabeledWindowRunner = std::function<WindowOutputs(const float* imu, const WindowLabels& labels)>;

// Per-frame outputs of a sequence of L frames.
struct SequenceOutputs {
  int64_t frames = 0;
  int64_t windows = 0;          // graph runs
  std::vector<float> sigma;     // [L, 72]
  std::vector<float> head_out;  // [L, 138]
  std::vector<float> rotmat;    // [L, 15, 3, 3]
  // Offline only (run_sequence): smoothing over the stitched sequence (SPEC §7), one
  // sim and one start frame t0 per window.
  std::vector<float> head_out_smoothed;  // [L, 138]
  std::vector<float> rotmat_smoothed;    // [L, 15, 3, 3], from the smoothed 6D
  std::vector<float> sim;                // [windows]
  std::vector<int64_t> window_t0;        // [windows]
  std::vector<double> window_ms;         // wall time of each graph run
};

// The window starts of the offline driver over L frames (SPEC §8): 0, T, 2T, … while
// the window fits, then one right-aligned at L − T (one window at 0 when L <= T).
std::vector<int64_t> offline_window_starts(int64_t T, int64_t L);
// How many there are (any L >= 1, nothing allocated).
inline int64_t offline_window_count(int64_t T, int64_t L) { return L <= T ? 1 : L / T + (L % T ? 1 : 0); }

// SPEC §8 online streaming over a whole recorded sequence: imu [L, 6, 12] normalised
// readings (SPEC §1 is per frame, so normalising first is the same). The schedule is
// StreamCore's (model/drivers/stream.h), the one implementation of the emission rule. Every
// frame is validated (check_frame).
SequenceOutputs run_stream(const Config& cfg, const float* imu, int64_t L, const WindowRunner& run);

// A whole sequence in memory (run_sequence, run_stream here; the CLI's offline and
// window modes, Python's run_sequence, the C API's) holds its input and every output:
// about 2.8 KB a frame here (inputs 288 B, sigma, head.out, rotmat and for offline
// models their smoothed copies), 7 KB in `imutext run` with its output tensors. Past
// kMaxSequenceFrames (2^20 frames, 4 h 51 min at 60 Hz, ~3 GB here, ~7.5 GB in the CLI)
// a call is refused with the figures: stream online models instead (`run --mode stream`,
// Stream), which hold one window whatever the length, or split the sequence.
constexpr int64_t kMaxSequenceFrames = int64_t{1} << 20;
// Throws Error naming L, its estimated bytes and the cap when L > kMaxSequenceFrames.
void check_sequence_length(const Config& cfg, int64_t L, const std::string& what);

// A warning for each label whose span lies wholly outside the L frames: it selects
// nothing (SPEC §5), and such a span is most often a mistake (frames given for seconds,
// another recording's labels). The front ends print them; the driver ignores the labels.
std::vector<std::string> spans_outside(const std::vector<SequenceLabel>& labels, int64_t L);

// One selected label of a window.
struct SelectedLabel {
  int index = 0;  // into the label list (the first of a merged run)
  int group = 0;
  int64_t start = 0, end = 0;  // span after merging (frames)
  float time = 0;              // midpoint of the overlap with the window, relative to t0
};

// SPEC §5 label selection for the window [t0, t0+T) of a sequence of n real frames:
// frame labels overlapping the window, sorted by (start, file index), equal texts in a
// row merged (span = hull); sequence labels overlapping the window (no span: [0, n)),
// all when fewer than seq_label_threshold, else the ⌈k/3⌉ with the largest overlap
// (ties: file order), sorted by (start, file index); frame labels first; at most
// max_labels. Throws on a group other than 0/1 or a frame label without a span.
std::vector<SelectedLabel> select_labels(const Config& cfg, const std::vector<SequenceLabel>& labels, int64_t n,
                                         int64_t t0);

// Sequence labels from an input file: label_tokens [N, context] I32, label_group [N] I32
// and label_span [N, 2] I32/I64 in frames ([-1, -1]: no span, sequence labels only).
// Texts are not stored, so equal token ids count as equal text. A file without
// label_tokens has no labels. Throws naming the tensor on a bad shape.
std::vector<SequenceLabel> read_sequence_labels(const Config& cfg, const SafeTensors& in);

// SPEC §8 offline driver: windows of T with hop T, the last one right-aligned to the end,
// a sequence shorter than T padded with its last frame; per window the labels of
// select_labels(); overlapping frames from the later window; SPEC §7 smoothing over the
// stitched head output. Labels with tokens and no `clip` run the model's CLIP tower once
// each (then `run` sees CLIP features only): through `tower` (the tower on the optimised
// kernels, in batches of up to max_labels) when given, else the plain engine's
// clip_feature_plain. imu [L, 6, 12] normalised, validated.
SequenceOutputs run_sequence(const Model& model, const float* imu, int64_t L, const std::vector<SequenceLabel>& labels,
                             const LabeledWindowRunner& run, ClipTower* tower = nullptr);

// SPEC §7 offline smoothing of head_out [L, head_out] (centred moving average of
// smooth_window frames, over the frames that exist) into smoothed [L, head_out] and the
// rotations of the smoothed 6D into rotmat [L, J, 3, 3]; either output may be null.
void smooth_sequence(const Config& cfg, const float* head_out, int64_t L, float* smoothed, float* rotmat);

// The two drivers on the planned graph: every window through `session`; labels given
// as token ids go through a ClipTower on the session's ISA and thread count.
SequenceOutputs run_stream(Session& session, const float* imu, int64_t L);
SequenceOutputs run_sequence(Session& session, const float* imu, int64_t L, const std::vector<SequenceLabel>& labels);

}  // namespace imutext
