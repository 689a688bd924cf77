// CLIP tokenizer (model/tokenizer.h): ClipTokenizer::tokenize of typical labels to the
// 77-token context, with a cold BPE cache (cleared in every iteration, so the time
// includes the clear of a few-entry map) and a warm one; and loading the vocabulary.
// The vocabulary is $IMUTEXT_CLIP_VOCAB, else ../shared/data/clip/bpe_simple_vocab_16e6.txt.gz
// next to the repository; without it the benchmarks report an error and skip.
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include <benchmark/benchmark.h>

#include "model/text/tokenizer.h"

namespace imutext::bench {
namespace {

std::string vocab_path() {
  if (const char* env = std::getenv("IMUTEXT_CLIP_VOCAB")) return env;
  const std::filesystem::path repo = std::filesystem::path(__FILE__).parent_path().parent_path();
  return (repo.parent_path() / "shared/data/clip/bpe_simple_vocab_16e6.txt.gz").string();
}

const ClipTokenizer* tokenizer() {
  static const std::unique_ptr<ClipTokenizer> tok = []() -> std::unique_ptr<ClipTokenizer> {
    if (!std::filesystem::exists(vocab_path())) return nullptr;
    return std::make_unique<ClipTokenizer>(ClipTokenizer::from_gz(vocab_path()));
  }();
  return tok.get();
}

const char* const kTexts[] = {
    "receive ball with both hands", "sit down",
    "a person walks forward slowly, then turns around and runs back to the starting point "
    "while waving both hands happily",  // 20 words
};

void bm_tokenize(benchmark::State& st, const char* text, bool warm) {
  const ClipTokenizer* tok = tokenizer();
  if (tok == nullptr) {
    st.SkipWithError(("CLIP vocabulary not found: " + vocab_path()).c_str());
    return;
  }
  tok->clear_cache();
  if (warm) tok->tokenize(text);
  for (auto _ : st) {
    if (!warm) tok->clear_cache();
    auto ids = tok->tokenize(text);
    benchmark::DoNotOptimize(ids.data());
  }
  st.counters["labels_per_s"] = benchmark::Counter(static_cast<double>(st.iterations()), benchmark::Counter::kIsRate);
}

void bm_load(benchmark::State& st) {
  if (!std::filesystem::exists(vocab_path())) {
    st.SkipWithError(("CLIP vocabulary not found: " + vocab_path()).c_str());
    return;
  }
  for (auto _ : st) {
    ClipTokenizer tok = ClipTokenizer::from_gz(vocab_path());
    benchmark::DoNotOptimize(&tok);
  }
}

struct Register {
  Register() {
    const char* names[] = {"receive_ball", "sit_down", "sentence20"};
    for (int i = 0; i < 3; ++i) {
      for (bool warm : {false, true}) {
        benchmark::RegisterBenchmark((std::string("tokenizer/") + names[i] + (warm ? "/warm" : "/cold")).c_str(),
                                     bm_tokenize, kTexts[i], warm)
            ->Unit(benchmark::kMicrosecond);
      }
    }
    benchmark::RegisterBenchmark("tokenizer/load_vocab_gz", bm_load)->Unit(benchmark::kMillisecond)->Iterations(5);
  }
} const kRegister;

}  // namespace
}  // namespace imutext::bench
