// SHA-256 (model/sha256.h): the CLIP digest a base offline model computes at load
// (SPEC §5: 152 MB of text.clip.* tensors), portable compression vs the x86 SHA
// extensions. Counter GBps = bytes hashed per second; 4 MB per call (an L3-sized
// slice: the load hashes an mmapped file, so the page cache is the source).
#include <cstddef>
#include <vector>

#include <benchmark/benchmark.h>

#include "model/io/sha256.h"

namespace imutext::bench {
namespace {

void bm_sha256(benchmark::State& st, Sha256::Impl impl) {
  if (impl == Sha256::Impl::kBest && !Sha256::sha_extensions_supported()) {
    st.SkipWithError("no SHA extensions on this CPU");
    return;
  }
  std::vector<std::byte> data(4 << 20);
  for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<std::byte>(i * 131 + 7);
  for (auto _ : st) {
    Sha256 h(impl);
    h.update(data);
    benchmark::DoNotOptimize(h.hex_digest());
  }
  st.counters["GBps"] = benchmark::Counter(static_cast<double>(data.size()) * static_cast<double>(st.iterations()),
                                           benchmark::Counter::kIsRate, benchmark::Counter::kIs1000);
}
BENCHMARK_CAPTURE(bm_sha256, portable, Sha256::Impl::kPortable)->Name("sha256/portable")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(bm_sha256, sha_extensions, Sha256::Impl::kBest)
    ->Name("sha256/sha-extensions")
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace imutext::bench
