// SPEC §8 offline sequences and SPEC §5 label selection, against tools/reference/
// sequence.py (weights/sequence.ref.tiny_offline_stress.safetensors: 167 frames, three
// windows, frame labels that merge, 17 sequence labels so k >= 15 selects ⌈k/3⌉).
#include <algorithm>
#include <filesystem>
#include <tuple>

#include <gtest/gtest.h>

#include "model/drivers/golden.h"
#include "model/drivers/sequence.h"
#include "model/graph/clip.h"
#include "model/graph/preprocess.h"
#include "model/graph/session.h"
#include "model/text/bank.h"
#include "model/text/text.h"
#include "tests/support/test_util.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;
const std::string kGolden = kDir + "/sequence.ref.tiny_offline_stress.safetensors";

struct Seq {
  Model model;
  SafeTensors golden;
  std::vector<float> imu;
  int64_t L;
  std::vector<SequenceLabel> labels;
};

Seq load() {
  Model m = Model::load(kDir + "/tiny_offline_stress.safetensors");
  SafeTensors g = SafeTensors::open(kGolden);
  const auto raw = g.to_f32("imu_raw");
  const int64_t L = g.info("imu_raw").shape[0];
  std::vector<float> imu(raw.size());
  normalize_imu(raw.data(), L, m.config.acc_scale, imu.data());
  auto labels = read_sequence_labels(m.config, g);
  return {std::move(m), std::move(g), std::move(imu), L, std::move(labels)};
}

void expect_outputs(const Seq& s, const SequenceOutputs& o) {
  ASSERT_EQ(o.frames, s.L);
  const int64_t L = s.L, Y = s.model.config.head_out();
  struct T {
    const char* name;
    std::vector<int64_t> shape;
    const std::vector<float>* data;
  };
  const std::vector<T> ts = {{"head.out", {L, Y}, &o.head_out},
                             {"head.out_smoothed", {L, Y}, &o.head_out_smoothed},
                             {"sim", {static_cast<int64_t>(o.sim.size())}, &o.sim}};
  for (const auto& t : ts) {
    const auto r = s.golden.to_f32(t.name, t.shape);
    const auto d = compare_tensor(t.name, t.shape, t.data->data(), r.data(), static_cast<int64_t>(r.size()));
    EXPECT_TRUE(d.ok) << t.name << ": rel_err " << d.rel_err << " tol " << d.tolerance;
  }
  // The reference leaves rotmat_smoothed out for size: the Gram-Schmidt of its smoothed 6D.
  const auto want = rotmat_of_rot6d(s.golden.to_f32("head.out_smoothed"), L, Y, 15);
  const auto d = compare_tensor("rotmat_smoothed", {L, 15, 3, 3}, o.rotmat_smoothed.data(), want.data(), L * 135);
  EXPECT_TRUE(d.ok) << "rotmat_smoothed: rel_err " << d.rel_err;
}

TEST(Sequence, LabelSelectionMatchesReference) {
  if (!std::filesystem::exists(kGolden)) GTEST_SKIP() << "no sequence golden";
  const Seq s = load();
  const auto idx = s.golden.to_i32("select.index");
  const auto time = s.golden.to_f32("select.time");
  const int K = s.model.config.max_labels;
  const int64_t starts[] = {0, 80, s.L - 80};
  for (int w = 0; w < 3; ++w) {
    const auto sel = select_labels(s.model.config, s.labels, s.L, starts[w]);
    int n = 0;
    while (n < K && idx[w * K + n] >= 0) ++n;
    ASSERT_EQ(static_cast<int>(sel.size()), n) << "window " << w;
    for (int k = 0; k < n; ++k) {
      EXPECT_EQ(sel[k].index, idx[w * K + k]) << "window " << w << " label " << k;
      EXPECT_EQ(sel[k].time, time[w * K + k]) << "window " << w << " label " << k;
    }
  }
}

TEST(Sequence, SessionMatchesReferenceOnOneAndTwoThreads) {
  if (!std::filesystem::exists(kGolden)) GTEST_SKIP() << "no sequence golden";
  const Seq s = load();
  const auto cm = CompiledModel::compile(s.model);
  for (int threads : {1, 2}) {
    Session session(cm, {.threads = threads});
    const auto o = run_sequence(s.model, s.imu.data(), s.L, s.labels,
                                [&](const float* w, const WindowLabels& lb) { return session.run(w, &lb); });
    EXPECT_EQ(o.windows, 3);
    EXPECT_EQ(o.window_t0, (std::vector<int64_t>{0, 80, s.L - 80}));
    expect_outputs(s, o);
  }
}

// The trained bank-only offline model (no text.clip.*) over the held-out sequence, its
// labels' features from its label bank, against sequence.py --bank on the same files
// (weights/sequence.ref.trained_offline.safetensors, made by make_defaults.sh: 4.3 MB,
// not committed). Label texts go through the same resolve_label_texts as `imutext eval`.
TEST(Sequence, TrainedOfflineWithBankMatchesReference) {
  const std::string ref = kDir + "/sequence.ref.trained_offline.safetensors";
  if (!std::filesystem::exists(ref)) GTEST_SKIP() << "no " << ref << " (tools/reference/make_defaults.sh makes it)";
  Model m = Model::load(kDir + "/trained_offline.safetensors");
  ASSERT_FALSE(m.params.has_clip()) << "the trained offline model ships bank-only";
  const SafeTensors in = SafeTensors::open(kDir + "/heldout/imu.safetensors");
  const auto raw = in.to_f32("imu_raw");
  const int64_t L = in.info("imu_raw").shape[0];
  std::vector<float> imu(raw.size());
  normalize_imu(raw.data(), L, m.config.acc_scale, imu.data());
  auto labels = read_labels_json(kDir + "/heldout/labels.json", nullptr, m.config.text->context);
  const LabelBank bank = LabelBank::load(kDir + "/trained_offline.bank.safetensors", m);
  const auto st = resolve_label_texts(m, labels, nullptr, &bank, 1);
  EXPECT_EQ(st.tower_labels, 0);
  for (const auto& l : labels)
    ASSERT_EQ(l.clip.size(), static_cast<size_t>(m.config.text->width)) << l.text << ": not resolved from the bank";
  Seq s{std::move(m), SafeTensors::open(ref), std::move(imu), L, std::move(labels)};
  // The SPEC §5 selection per window, as the reference made it.
  const auto idx = s.golden.to_i32("select.index");
  const int K = s.model.config.max_labels, T = s.model.config.frames;
  ASSERT_EQ(static_cast<int64_t>(idx.size()), K * ((L + T - 1) / T));
  for (int64_t w = 0; w * K < static_cast<int64_t>(idx.size()); ++w) {
    const auto sel = select_labels(s.model.config, s.labels, L, std::min(w * T, L - T));
    for (int k = 0; k < K; ++k)
      EXPECT_EQ(k < static_cast<int>(sel.size()) ? sel[k].index : -1, idx[w * K + k]) << "window " << w;
  }
  const auto cm = CompiledModel::compile(s.model);
  for (int threads : {1, 2}) {
    Session session(cm, {.threads = threads});
    expect_outputs(s, run_sequence(s.model, s.imu.data(), L, s.labels,
                                   [&](const float* w, const WindowLabels& lb) { return session.run(w, &lb); }));
  }
  expect_outputs(s, run_sequence(s.model, s.imu.data(), L, s.labels, [&](const float* w, const WindowLabels& lb) {
                   return run_window_plain(s.model, w, &lb);
                 }));
}

TEST(Sequence, PlainEngineMatchesReference) {
  if (!std::filesystem::exists(kGolden)) GTEST_SKIP() << "no sequence golden";
  const Seq s = load();
  const auto o = run_sequence(s.model, s.imu.data(), s.L, s.labels, [&](const float* w, const WindowLabels& lb) {
    return run_window_plain(s.model, w, &lb);
  });
  expect_outputs(s, o);
}

// Labels given as tokens, with a tower: features from the CLIP tower on the optimised
// kernels (not the scalar clip_feature_plain), batched; the fast sequence agrees with the
// reference and with the plain engine's; a bad label is named by its index in the list.
TEST(Sequence, FastEngineTokenLabelsRunTheClipTower) {
  if (!std::filesystem::exists(kGolden)) GTEST_SKIP() << "no sequence golden";
  Seq s = load();
  const auto cm = CompiledModel::compile(s.model);
  Session session(cm, {.threads = 2});
  ClipTower tower(s.model, 2);
  const auto fast = run_sequence(
      s.model, s.imu.data(), s.L, s.labels, [&](const float* w, const WindowLabels& lb) { return session.run(w, &lb); },
      &tower);
  EXPECT_GT(tower.last_rows(), 0) << "the CLIP tower did not run";
  EXPECT_LT(tower.last_rows(), tower.last_full_rows());
  expect_outputs(s, fast);
  const auto plain = run_sequence(s.model, s.imu.data(), s.L, s.labels, [&](const float* w, const WindowLabels& lb) {
    return run_window_plain(s.model, w, &lb);
  });
  const int64_t Y = s.model.config.head_out();
  for (const auto& [name, a, b] : {std::tuple{"head.out", &fast.head_out, &plain.head_out},
                                   std::tuple{"head.out_smoothed", &fast.head_out_smoothed, &plain.head_out_smoothed},
                                   std::tuple{"rotmat_smoothed", &fast.rotmat_smoothed, &plain.rotmat_smoothed},
                                   std::tuple{"sim", &fast.sim, &plain.sim}}) {
    ASSERT_EQ(a->size(), b->size()) << name;
    const auto d = compare_tensor(name, {}, a->data(), b->data(), static_cast<int64_t>(b->size()));
    EXPECT_TRUE(d.ok) << name << ": fast vs plain rel_err " << d.rel_err;
  }
  EXPECT_EQ(fast.head_out.size(), static_cast<size_t>(s.L * Y));
  s.labels[3].tokens[1] = s.model.config.text->vocab;  // outside the vocabulary
  EXPECT_ERROR(run_sequence(
                   s.model, s.imu.data(), s.L, s.labels,
                   [&](const float* w, const WindowLabels& lb) { return session.run(w, &lb); }, &tower),
               "labels: label 3", "outside the vocabulary");
}

// A sequence shorter than T is one window padded with its last frame; smoothing runs
// over the L real frames only.
TEST(Sequence, ShortSequenceIsOnePaddedWindow) {
  if (!std::filesystem::exists(kGolden)) GTEST_SKIP() << "no sequence golden";
  const Seq s = load();
  const Config& cfg = s.model.config;
  const int64_t L = 37;
  std::vector<SequenceLabel> labels = {s.labels[0], s.labels.back()};
  labels[1].has_span = false;
  const auto o = run_sequence(s.model, s.imu.data(), L, labels, [&](const float* w, const WindowLabels& lb) {
    return run_window_plain(s.model, w, &lb);
  });
  ASSERT_EQ(o.windows, 1);
  std::vector<float> win(cfg.frames * 72);
  for (int i = 0; i < cfg.frames; ++i)
    std::copy_n(s.imu.data() + std::min<int64_t>(i, L - 1) * 72, 72, win.data() + i * 72);
  WindowLabels lb;
  const auto sel = select_labels(cfg, labels, L, 0);
  ASSERT_EQ(sel.size(), 2u);
  EXPECT_EQ(sel[1].time, 18.5f);  // sequence label without span: [0, 37)
  lb.n = 2;
  for (const auto& x : sel) {
    lb.tokens.insert(lb.tokens.end(), labels[x.index].tokens.begin(), labels[x.index].tokens.end());
    lb.group.push_back(x.group), lb.time.push_back(x.time);
  }
  const auto w = run_window_plain(s.model, win.data(), &lb);
  const auto d = compare_tensor("head.out", {}, o.head_out.data(), w.head_out.data(), L * cfg.head_out());
  EXPECT_LT(d.rel_err, 1e-6);
  EXPECT_EQ(o.sim[0], w.sim);
}

SequenceLabel lab(std::string text, int group, int64_t s = -1, int64_t e = -1) {
  SequenceLabel l;
  l.text = std::move(text), l.group = group;
  if (s >= 0) l.has_span = true, l.start = s, l.end = e;
  return l;
}

TEST(Sequence, SelectLabelsRules) {
  Config cfg;  // T 80, threshold 15, max 32
  // Frame labels: sorted by (start, index), equal neighbours merged, outside dropped.
  std::vector<SequenceLabel> ls = {lab("b", 1, 30, 50),  lab("a", 1, 10, 20), lab("a", 1, 15, 40),
                                   lab("c", 1, 90, 100), lab("a", 1, 60, 70), lab("s", 0)};
  auto sel = select_labels(cfg, ls, 200, 0);
  ASSERT_EQ(sel.size(), 4u);
  EXPECT_EQ(sel[0].index, 1);
  EXPECT_EQ(sel[0].start, 10);
  EXPECT_EQ(sel[0].end, 40);
  EXPECT_EQ(sel[0].time, 25.f);
  EXPECT_EQ(sel[1].index, 0);
  EXPECT_EQ(sel[1].time, 40.f);
  EXPECT_EQ(sel[2].index, 4);
  EXPECT_EQ(sel[2].time, 65.f);  // "a" again, not adjacent: kept;
  EXPECT_EQ(sel[3].index, 5);
  EXPECT_EQ(sel[3].group, 0);
  EXPECT_EQ(sel[3].time, 40.f);
  // Window [120, 200): the sequence label covers [0, 200), time 40.
  sel = select_labels(cfg, ls, 200, 120);
  ASSERT_EQ(sel.size(), 1u);
  EXPECT_EQ(sel[0].time, 40.f);
  // k = 16 sequence labels → ⌈16/3⌉ = 6 with the largest overlap, ties in file order.
  std::vector<SequenceLabel> seq;
  for (int i = 0; i < 16; ++i) seq.push_back(lab("s" + std::to_string(i), 0, i * 3, 80 - (i % 4)));
  sel = select_labels(cfg, seq, 80, 0);
  ASSERT_EQ(sel.size(), 6u);
  std::vector<int> got;
  for (auto& x : sel) got.push_back(x.index);
  EXPECT_EQ(got, (std::vector<int>{0, 1, 2, 3, 4, 5}));  // overlaps 80,76,72,68,64,60 …
  // k = 14: all of them.
  seq.resize(14);
  EXPECT_EQ(select_labels(cfg, seq, 80, 0).size(), 14u);
  // max_labels: frame labels first, the last dropped.
  cfg.max_labels = 3;
  std::vector<SequenceLabel> many = {lab("s", 0), lab("x", 1, 0, 5), lab("y", 1, 1, 5), lab("z", 1, 2, 5)};
  sel = select_labels(cfg, many, 80, 0);
  ASSERT_EQ(sel.size(), 3u);
  EXPECT_EQ(sel[0].index, 1);
  EXPECT_EQ(sel[2].index, 3);
  // Errors: group, frame label without span.
  EXPECT_THROW(select_labels(cfg, {lab("q", 2)}, 80, 0), Error);
  EXPECT_THROW(select_labels(cfg, {lab("q", 1)}, 80, 0), Error);
  int64_t a, b;
  EXPECT_TRUE(span_frames(0.5, 1.0, a, b));
  EXPECT_EQ(a, 30);
  EXPECT_EQ(b, 60);
  EXPECT_FALSE(span_frames(1.0, 1.005, a, b));  // empty after rounding
}

TEST(Sequence, RejectsBadInput) {
  if (!std::filesystem::exists(kGolden)) GTEST_SKIP() << "no sequence golden";
  Seq s = load();
  s.imu[40 * 72 + 2 * 12 + 5] = 3.f;  // frame 40, sensor 2: not a rotation
  try {
    run_sequence(s.model, s.imu.data(), s.L, s.labels,
                 [](const float*, const WindowLabels&) { return WindowOutputs{}; });
    FAIL() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame 40, sensor 2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace imutext
