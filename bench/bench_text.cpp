// The text path at the base model's shapes: the CLIP tower on 8 labels (1 and 2
// threads), and the offline window with 8 labels cold (tower runs), warm (cache hits)
// and from a bank. Needs the base offline files of command 1 and CLIP's vocabulary;
// skipped with a message otherwise.
#include <filesystem>
#include <memory>

#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>

#include "model/drivers/golden.h"
#include "model/graph/session.h"
#include "model/text/text.h"

namespace imutext {
namespace {

const std::string kWeights = std::string(IMUTEXT_SOURCE_DIR) + "/weights";
const std::string kVocab = std::string(IMUTEXT_SOURCE_DIR) + "/../shared/data/clip/bpe_simple_vocab_16e6.txt.gz";

struct Base {
  Model model;
  GoldenInputs in;
  std::vector<std::string> texts;
  std::unique_ptr<ClipTokenizer> tok;
  std::unique_ptr<LabelBank> bank;
};

Base* base() {
  static std::unique_ptr<Base> b = [] {
    std::unique_ptr<Base> r;
    if (!std::filesystem::exists(kWeights + "/base_offline.bank.safetensors") || !std::filesystem::exists(kVocab))
      return r;
    Model m = Model::load(kWeights + "/base_offline.safetensors");
    const SafeTensors g = SafeTensors::open(kWeights + "/base_offline.golden.safetensors");
    GoldenInputs in = read_golden_inputs(m, g);
    const nlohmann::json meta = nlohmann::json::parse(g.metadata_value("imutext.golden"));
    std::vector<std::string> texts = meta.at("labels").get<std::vector<std::string>>();
    r.reset(new Base{std::move(m), std::move(in), std::move(texts), nullptr, nullptr});
    r->tok = std::make_unique<ClipTokenizer>(ClipTokenizer::from_gz(kVocab));
    r->bank = std::make_unique<LabelBank>(LabelBank::load(kWeights + "/base_offline.bank.safetensors", r->model));
    return r;
  }();
  return b.get();
}

void BM_ClipTower(benchmark::State& st) {
  Base* b = base();
  if (!b) return st.SkipWithError("needs weights/base_offline.* (command 1) and CLIP's vocabulary");
  ClipTower tower(b->model, static_cast<int>(st.range(0)));
  std::vector<float> f(static_cast<size_t>(b->in.labels.n) * b->model.config.text->width);
  for (auto _ : st) tower.run(b->in.labels.tokens.data(), b->in.labels.n, f.data());
  st.counters["labels"] = b->in.labels.n;
  st.counters["rows_computed"] = static_cast<double>(tower.last_rows());
  st.counters["rows_full"] = static_cast<double>(tower.last_full_rows());
}
BENCHMARK(BM_ClipTower)
    ->Name("text/clip-tower-8-labels/threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// mode 0: bank features; 1: warm cache (tokenizer + tower once); 2: cold (tower every window).
void BM_OfflineWindow(benchmark::State& st) {
  Base* b = base();
  if (!b) return st.SkipWithError("needs weights/base_offline.* (command 1) and CLIP's vocabulary");
  const int mode = static_cast<int>(st.range(0));
  // the text encoder every window, as the labels were new (they are the same every
  // iteration, which reuse_text would skip)
  Session s(CompiledModel::compile(b->model), {.threads = 2, .reuse_text = false});
  LabelEncoder enc(b->model, b->tok.get(), mode == 0 ? b->bank.get() : nullptr, 2, mode == 2 ? 0 : 1024);
  WindowLabels lb = b->in.labels;
  lb.tokens.clear();
  lb.clip.resize(b->texts.size() * b->model.config.text->width);
  for (auto _ : st) {
    enc.encode(b->texts, lb.clip.data());
    s.run(b->in.imu.data(), &lb);
  }
}
BENCHMARK(BM_OfflineWindow)
    ->Name("text/offline-window-8-labels/bank0-warm1-cold2")
    ->Arg(0)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace imutext
