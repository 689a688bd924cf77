// Text as input: bank, cache and tower give the same features; text → tokens → outputs
// matches the PyTorch export with real CLIP text; labels files as users write them.
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "model/drivers/golden.h"
#include "model/drivers/sequence.h"
#include "model/graph/session.h"
#include "model/text/text.h"
#include "tests/support/test_util.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;
const std::string kVocab = std::string(IMUTEXT_SHARED_DIR) + "/data/clip/bpe_simple_vocab_16e6.txt.gz";

bool have_base() {
  return std::filesystem::exists(kDir + "/base_offline.golden.safetensors") &&
         std::filesystem::exists(kDir + "/base_offline.bank.safetensors") && std::filesystem::exists(kVocab);
}

std::vector<std::string> golden_texts(const SafeTensors& g) {
  const nlohmann::json meta = nlohmann::json::parse(g.metadata_value("imutext.golden"));
  std::vector<std::string> t;
  for (const auto& s : meta.at("labels")) t.push_back(s);
  return t;
}

TEST(Text, BankCacheAndTowerAgree) {
  if (!have_base()) GTEST_SKIP() << "needs the base offline files (command 1) and " << kVocab;
  const Model m = Model::load(kDir + "/base_offline.safetensors");
  const ClipTokenizer tok = ClipTokenizer::from_gz(kVocab);
  const LabelBank bank = LabelBank::load(kDir + "/base_offline.bank.safetensors", m);
  const SafeTensors g = SafeTensors::open(kDir + "/base_offline.golden.safetensors");
  const auto texts = golden_texts(g);
  const size_t w = m.config.text->width, n = texts.size();
  std::vector<float> tower(n * w), cached(n * w), banked(n * w);
  LabelEncoder plain(m, &tok, nullptr, 2);
  plain.encode(texts, tower.data());
  EXPECT_EQ(plain.stats().tower_labels, static_cast<int64_t>(n));
  plain.encode(texts, cached.data());
  EXPECT_EQ(plain.stats().cache_hits, static_cast<int64_t>(n));
  EXPECT_EQ(tower, cached) << "a cache hit must return the tower's own bits";
  LabelEncoder with_bank(m, &tok, &bank, 2);
  with_bank.encode(texts, banked.data());
  EXPECT_EQ(with_bank.stats().bank_hits, static_cast<int64_t>(n));
  EXPECT_EQ(with_bank.stats().tower_labels, 0);
  const auto d = compare_tensor("clip", {}, tower.data(), banked.data(), static_cast<int64_t>(tower.size()));
  EXPECT_LT(d.rel_err, 1e-4) << "C++ tower vs PyTorch-built bank";
  const auto ref = g.to_f32("text.clip.out");
  EXPECT_LT(compare_tensor("clip", {}, tower.data(), ref.data(), static_cast<int64_t>(ref.size())).rel_err, 1e-4);
}

TEST(Text, FromTextToOutputsMatchesReference) {
  if (!have_base()) GTEST_SKIP() << "needs the base offline files (command 1) and " << kVocab;
  const Model m = Model::load(kDir + "/base_offline.safetensors");
  const ClipTokenizer tok = ClipTokenizer::from_gz(kVocab);
  const SafeTensors g = SafeTensors::open(kDir + "/base_offline.golden.safetensors");
  GoldenInputs in = read_golden_inputs(m, g);
  const auto texts = golden_texts(g);
  ASSERT_EQ(static_cast<int>(texts.size()), in.labels.n);
  // Our tokenizer reproduces the exporter's ids exactly...
  std::vector<int32_t> ids;
  for (const auto& t : texts) {
    const auto v = tok.tokenize(t, m.config.text->context);
    ids.insert(ids.end(), v.begin(), v.end());
  }
  EXPECT_EQ(ids, in.labels.tokens);
  // ...and text → features → window matches the PyTorch outputs.
  LabelEncoder enc(m, &tok, nullptr, 2);
  in.labels.clip.resize(texts.size() * m.config.text->width);
  enc.encode(texts, in.labels.clip.data());
  in.labels.tokens.clear();
  Session s(CompiledModel::compile(m), {.threads = 2});
  const WindowOutputs& o = s.run(in.imu.data(), &in.labels);
  for (const auto& t : window_output_tensors(m.config, o)) {
    if (!g.has(t.name)) continue;
    const auto r = g.to_f32(t.name, t.shape);
    const auto d = compare_tensor(t.name, t.shape, t.data.data(), r.data(), static_cast<int64_t>(r.size()));
    EXPECT_TRUE(d.ok) << t.name << " rel_err " << d.rel_err;
  }
}

TEST(Text, CacheIsBoundedLeastRecentlyUsed) {
  if (!have_base()) GTEST_SKIP() << "needs the base offline files (command 1) and " << kVocab;
  const Model m = Model::load(kDir + "/base_offline.safetensors");
  const ClipTokenizer tok = ClipTokenizer::from_gz(kVocab);
  LabelEncoder enc(m, &tok, nullptr, 1, /*cache_capacity=*/2);
  std::vector<float> f(3 * m.config.text->width);
  const std::vector<std::string> abc = {"walk", "sit down", "wave"};
  enc.encode(abc, f.data());
  EXPECT_EQ(enc.cache_size(), 2u);
  enc.encode(std::vector<std::string>{"wave"}, f.data());  // most recent: cached
  EXPECT_EQ(enc.stats().cache_hits, 1);
  enc.encode(std::vector<std::string>{"walk"}, f.data());  // evicted first: tower again
  EXPECT_EQ(enc.stats().tower_labels, 4);
  LabelEncoder none(m, nullptr, nullptr, 1);
  EXPECT_ERROR(none.encode(std::vector<std::string>{"jump"}, f.data()), "'jump'", "no label bank was given",
               "no CLIP tokenizer");
}

std::string write_json(const std::string& name, const std::string& body) {
  const std::string p = (std::filesystem::temp_directory_path() / name).string();
  std::ofstream(p) << body;
  return p;
}

TEST(Text, LabelsFileListAndBabel) {
  std::vector<std::string> warn;
  auto l = read_labels_json(write_json("l1.json", R"([
    {"text": "walk", "group": "frame", "start_s": 0.5, "end_s": 2.0},
    {"text": "a person exercises", "group": "sequence"},
    {"text": "jump", "group": 1, "start": 10, "end": 30, "tokens": [49406, 3538, 49407]},
    {"text": "blink", "group": "frame", "start_s": 1.0, "end_s": 1.004}])"),
                            &warn);
  ASSERT_EQ(l.size(), 3u);
  EXPECT_EQ(l[0].start, 30);  // floor(0.5·60 + 0.5)
  EXPECT_EQ(l[0].end, 120);
  EXPECT_EQ(l[1].group, 0);
  EXPECT_FALSE(l[1].has_span);
  EXPECT_EQ(l[2].start, 10);
  ASSERT_EQ(l[2].tokens.size(), 77u);
  EXPECT_EQ(l[2].tokens[1], 3538);
  EXPECT_EQ(l[2].tokens[3], 0);
  EXPECT_ERROR(
      read_labels_json(write_json("l7.json", R"([{"text": "x", "group": 1, "start": 0.5, "end": 3}])"), nullptr),
      "frames", "integers");
  ASSERT_EQ(warn.size(), 1u);
  EXPECT_NE(warn[0].find("blink"), std::string::npos);
  auto b = read_labels_json(write_json("l2.json", R"({"seq_ann": {"labels": [{"raw_label": "dance"}]},
    "frame_ann": {"labels": [{"raw_label": "spin", "start_t": 1.0, "end_t": 1.5}]}})"),
                            nullptr);
  ASSERT_EQ(b.size(), 2u);
  EXPECT_EQ(b[0].text, "spin");
  EXPECT_EQ(b[0].start, 60);
  EXPECT_EQ(b[1].text, "dance");
  EXPECT_ERROR(read_labels_json(write_json("l3.json", R"([{"group": "frame"}])"), nullptr), "label 0", "text");
  EXPECT_ERROR(read_labels_json(write_json("l4.json", R"([{"text": "x", "group": "pose"}])"), nullptr), "group");
  EXPECT_ERROR(read_labels_json(write_json("l5.json", R"([{"text": "x", "group": "frame"}])"), nullptr),
               "frame label needs");
  EXPECT_ERROR(read_labels_json(write_json("l6.json", R"([{"text": "x")"), nullptr), "not valid JSON");
  EXPECT_ERROR(read_labels_json("/nonexistent/l.json", nullptr), "cannot open");
}

// Malformed structure and absurd numbers: an Error naming the file and the entry
// (these threw nlohmann's own exceptions or cast 1e300 to int64, undefined behaviour).
TEST(Text, LabelsFileHostileInput) {
  auto parse = [](const char* text) { return parse_labels_json(text, "bad.json", nullptr); };
  EXPECT_ERROR(parse(R"({"frame_ann": {"labels": [1]}})"), "bad.json", "\"frame_ann\"", "must be an object");
  EXPECT_ERROR(parse(R"({"seq_ann": {"text": "walk"}})"), "bad.json", "\"seq_ann\"", "list \"labels\"");
  EXPECT_ERROR(parse(R"({"frame_ann": {"labels": [{"raw_label": "a", "start_t": 1}]}})"), "label 0",
               "both \"start_s\" and \"end_s\"");
  EXPECT_ERROR(parse(R"([{"text": "w", "group": 1, "start_s": 1e300, "end_s": 1e301}])"), "label 0", "\"start_s\"",
               "past the limit");
  EXPECT_ERROR(parse(R"([{"text": "w", "group": 1, "start": 0, "end": 1e30}])"), "label 0", "\"end\"",
               "past the limit");
  EXPECT_ERROR(parse(R"([{"text": "w", "group": 0, "tokens": [49406, -1]}])"), "label 0", "non-negative");
  EXPECT_ERROR(parse(R"([{"text": "w", "group": 0, "tokens": [4294967296]}])"), "label 0", "non-negative");
  // At the limit: accepted (1e9 frames; 1e9/60 s rounds to 1e9 frames).
  const auto ok = parse(R"([{"text": "w", "group": 1, "start": 0, "end": 1000000000}])");
  ASSERT_EQ(ok.size(), 1u);
  EXPECT_EQ(ok[0].end, 1000000000);
}

// One strict reader: each case has one rule, the same as the
// label_span tensor's and the C API's.
TEST(Text, LabelsFileOneRulePerCase) {
  auto parse = [](std::string_view text, std::vector<std::string>* w = nullptr) {
    return parse_labels_json(text, "l.json", w, 77);
  };
  using namespace std::string_literals;
  // A NUL byte (the parser stopped there and took the rest for nothing).
  EXPECT_ERROR(parse("[{\"text\": \"walk\", \"group\": 0}]\0garbage"s), "l.json", "byte 30 is NUL");
  // A key twice: refused, not the last taken (also inside BABEL's objects).
  EXPECT_ERROR(parse(R"([{"text": "walk", "text": "run", "group": 0}])"), "l.json", "key 'text' appears twice");
  EXPECT_ERROR(parse(R"({"seq_ann": {"labels": [], "labels": [{"raw_label": "a"}]}})"), "key 'labels' appears twice");
  // An unknown key (a typo would drop the span silently).
  EXPECT_ERROR(parse(R"([{"text": "walk", "group": 1, "strat": 0, "end": 9}])"), "label 0", "unknown key 'strat'");
  // Inverted spans are errors, in frames and in seconds (a warning before, an error as a tensor).
  EXPECT_ERROR(parse(R"([{"text": "walk", "group": 1, "start": 9, "end": 3}])"), "label 0", "\"end\" = 3 is before");
  EXPECT_ERROR(parse(R"([{"text": "walk", "group": 1, "start_s": 2, "end_s": 1}])"), "label 0", "before");
  // Seconds and frames both: refused (seconds won silently).
  EXPECT_ERROR(parse(R"([{"text": "walk", "group": 1, "start": 0, "end": 9, "start_s": 0, "end_s": 1}])"), "in frames",
               "or in seconds", "not both");
  // tokens without text: a label (docs/streaming.md allows it).
  const auto tok = parse(R"([{"group": 0, "tokens": [49406, 1, 49407]}])");
  ASSERT_EQ(tok.size(), 1u);
  EXPECT_TRUE(tok[0].text.empty());
  EXPECT_EQ(tok[0].tokens.size(), 77u);
  EXPECT_ERROR(parse(R"([{"group": 0}])"), "label 0", "needs a string \"text\" or \"tokens\"");
  // An empty span is dropped with a warning (it selects nothing, as in a tensor); a span
  // wholly outside the sequence is kept and warned of where the length is known.
  std::vector<std::string> w;
  const auto l = parse(R"([{"text": "a", "group": 1, "start": 5, "end": 5},
                           {"text": "b", "group": 1, "start": 400, "end": 500}])",
                       &w);
  ASSERT_EQ(l.size(), 1u);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("empty span, dropped"), std::string::npos) << w[0];
  const auto out = spans_outside(l, 317);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NE(out[0].find("label 0 ('b'): span [400, 500) lies outside the sequence's 317 frames"), std::string::npos)
      << out[0];
  EXPECT_TRUE(spans_outside(l, 401).empty());
}

}  // namespace
}  // namespace imutext
