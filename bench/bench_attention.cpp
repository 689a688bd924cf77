// Attention kernels at the base shapes (SPEC §2), every supported variant, single
// thread, whole work range per call. Flops counted as 4·(query·key pairs)·head width
// (2 for q·k, 2 for p·v; softmax not counted):
//   window  4·L·I·D          (L/I windows of I² pairs per head)
//   UGSA    4·T·36·c         (6×6 pairs per frame, all heads)
//   self    4·pairs·w        (pairs = L² or L(L+1)/2 causal)
//   cross   4·T·Nk·C
// Counters: GFLOPs, pct_peak (bench/machine.h).
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "bench/machine.h"
#include "kernels/attention/attention.h"

namespace imutext::bench {
namespace {

std::vector<float> rnd(size_t n, unsigned seed, float lo = -2.f, float hi = 2.f) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<float> d(lo, hi);
  std::vector<float> v(n);
  for (auto& f : v) f = d(g);
  return v;
}

void flops(benchmark::State& st, double f) {
  const double gf = f / 1e9 * static_cast<double>(st.iterations());
  st.counters["GFLOPs"] = benchmark::Counter(gf, benchmark::Counter::kIsRate);
  st.counters["pct_peak"] = benchmark::Counter(gf * 100.0 / peak_gflops(), benchmark::Counter::kIsRate);
}

void bm_window(benchmark::State& st, AttentionVariant v, int L, int D, int heads, int I, int shift) {
  const auto qkv = rnd(static_cast<size_t>(L) * 3 * D, 1),
             rb = rnd(static_cast<size_t>(2 * I - 1) * heads, 2, -1.f, 1.f);
  std::vector<float> table(window_attention_table_floats(L, heads, I)), out(static_cast<size_t>(L) * D);
  window_attention_table(rb.data(), L, heads, I, I, shift, table.data());
  for (auto _ : st) {
    v.window(qkv.data(), out.data(), L, D, heads, I, shift, table.data(), 0, heads * (L / I));
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  flops(st, 4.0 * L * I * D);
}

void bm_ugsa(benchmark::State& st, AttentionVariant v, int T, int c, int heads) {
  const auto qkv = rnd(static_cast<size_t>(T) * 6 * 3 * c, 3), u = rnd(static_cast<size_t>(T) * 6, 4, 0.5f, 3.f);
  std::vector<float> out(static_cast<size_t>(T) * 6 * c);
  for (auto _ : st) {
    v.ugsa(qkv.data(), u.data(), T, c, heads, out.data(), 0, T);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  flops(st, 4.0 * T * 36 * c);
}

void bm_self(benchmark::State& st, AttentionVariant v, int L, int w, int heads, bool causal, bool pad) {
  const auto qkv = rnd(static_cast<size_t>(L) * 3 * w, 5);
  std::vector<uint8_t> valid(L, 1);
  if (pad) valid[L - 1] = 0;
  std::vector<float> out(static_cast<size_t>(L) * w);
  for (auto _ : st) {
    v.self(qkv.data(), L, w, heads, causal, pad ? valid.data() : nullptr, out.data(), 0, L);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  flops(st, 4.0 * w * (causal ? L * (L + 1) / 2.0 : double(L) * L));
}

void bm_cross(benchmark::State& st, AttentionVariant v, int T, int Nk, int C, int heads) {
  const auto q = rnd(static_cast<size_t>(T) * C, 6), kv = rnd(static_cast<size_t>(Nk) * 2 * C, 7);
  std::vector<uint8_t> valid(Nk, 1);
  if (Nk > 2) valid[Nk - 1] = 0;
  std::vector<float> out(static_cast<size_t>(T) * C);
  for (auto _ : st) {
    v.cross(q.data(), kv.data(), T, Nk, C, heads, valid.data(), out.data(), 0, T);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  flops(st, 4.0 * T * Nk * C);
}

struct Register {
  Register() {
    for (const AttentionVariant& v : attention_variants()) {
      if (!v.supported()) continue;
      const std::string n(v.name);
      benchmark::RegisterBenchmark((n + "/window/htt0_L80_D96_h3").c_str(), bm_window, v, 80, 96, 3, 20, 0);
      benchmark::RegisterBenchmark((n + "/window/htt0_L80_D96_h3_shift10").c_str(), bm_window, v, 80, 96, 3, 20, 10);
      benchmark::RegisterBenchmark((n + "/window/htt1_L40_D192_h6").c_str(), bm_window, v, 40, 192, 6, 20, 0);
      benchmark::RegisterBenchmark((n + "/window/htt1_L40_D192_h6_shift10").c_str(), bm_window, v, 40, 192, 6, 20, 10);
      benchmark::RegisterBenchmark((n + "/window/htt2_L20_D384_h12").c_str(), bm_window, v, 20, 384, 12, 20, 0);
      benchmark::RegisterBenchmark((n + "/ugsa/T80_c16_h2").c_str(), bm_ugsa, v, 80, 16, 2);
      benchmark::RegisterBenchmark((n + "/self/clip_L77_w512_h8_causal").c_str(), bm_self, v, 77, 512, 8, true, false);
      benchmark::RegisterBenchmark((n + "/self/text_L33_w512_h8_pad").c_str(), bm_self, v, 33, 512, 8, false, true);
      for (int nk : {1, 9, 33})
        benchmark::RegisterBenchmark((n + "/cross/T80_C96_h3_Nk" + std::to_string(nk)).c_str(), bm_cross, v, 80, nk, 96,
                                     3);
    }
  }
} const kRegister;

}  // namespace
}  // namespace imutext::bench
