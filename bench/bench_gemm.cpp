// GEMM at every Linear shape of the base model (SPEC §3–§7): ours (every supported
// variant of gemm_variants(), on weights packed once), oneDNN's matmul primitive on
// weights reordered once into its preferred layout (format_tag::any), and Eigen.
// fp32 and bf16 (ours: the bf16-gemm variants; oneDNN: "onednn-bf16"), bias included (kBias epilogue; ours also with
// the fused GELU, ".../gelu"), single thread; ".../cold" is ours with the weights out of cache, as in the graph.
// Counters: GFLOPs = 2·M·N·K / time, pct_peak = that as a share of the measured FMA peak (bench/peak.h).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <benchmark/benchmark.h>

#include "bench/gemm_eigen.h"
#include "bench/peak.h"
#include "kernels/common/cpu.h"
#include "kernels/gemm/gemm.h"
#include "oneapi/dnnl/dnnl.hpp"
#include "tests/gemm_shapes.h"

#define EIGEN_LINEAR_NAME eigen_linear_avx2
#include "bench/eigen_linear.inc"

namespace imutext::bench {
namespace {

// M×K→N of every Linear in the base model, from the graph's plan: tests/gemm_shapes.h,
// the list test_gemm.cpp checks. The merge has no bias in the model; here every shape runs with a bias, like
// oneDNN's and Eigen's, to compare like for like.
using Shape = GemmShape;

struct Aligned {
  void operator()(float* p) const { std::free(p); }
};
using Buf = std::unique_ptr<float[], Aligned>;
Buf alloc(size_t n) { return Buf(static_cast<float*>(std::aligned_alloc(64, ((n * 4 + 63) / 64) * 64))); }
std::vector<float> rnd(size_t n, unsigned seed) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<float> d(-1.f, 1.f);
  std::vector<float> v(n);
  for (auto& f : v) f = d(g);
  return v;
}

// pct_peak: of the float32 FMA peak, or for bf16 of the vdpbf16ps peak where the CPU
// has one (the widening bf16 variant runs float32 FMAs: its peak is the FMA one).
void set_counters(benchmark::State& st, const Shape& s, bool bf16_dot = false) {
  const double gflop = 2.0 * s.M * s.N * s.K / 1e9 * static_cast<double>(st.iterations());
  st.counters["GFLOPs"] = benchmark::Counter(gflop, benchmark::Counter::kIsRate);
  const double peak = bf16_dot ? peak_bf16_gflops() : peak_gflops();
  st.counters["pct_peak"] = benchmark::Counter(gflop * 100.0 / peak, benchmark::Counter::kIsRate);
}

void bm_ours(benchmark::State& st, Shape s, GemmVariant v, Epilogue e) {
  const auto w = rnd(static_cast<size_t>(s.N) * s.K, 1), b = rnd(s.N, 2), xs = rnd(static_cast<size_t>(s.M) * s.K, 3);
  Buf packed = alloc(gemm_packed_floats(s.N, s.K, v.isa, v.type));
  gemm_pack(w.data(), b.data(), s.N, s.K, v.isa, packed.get(), v.type);
  const PackedGemm pw = gemm_packed(packed.get(), s.N, s.K, v.isa, v.type);
  Buf x = alloc(static_cast<size_t>(s.M) * s.K), y = alloc(static_cast<size_t>(s.M) * s.N);
  std::copy(xs.begin(), xs.end(), x.get());
  for (auto _ : st) {
    v.run(pw, x.get(), s.M, s.K, y.get(), s.N, e, 0, s.N);
    benchmark::DoNotOptimize(y.get());
    benchmark::ClobberMemory();
  }
  set_counters(st, s, v.needs_avx512_bf16);
}

// A default variant with the weights cold, as in the graph, where a window streams
// 20 MB of prepacked weights (base online) through a 1–2 MB L2: enough packed copies to
// fill 64 MB, a different one every call, so each call reads its weights from L3 or
// DRAM. The hot/cold ratio is the cache cost of the shape.
void bm_ours_cold(benchmark::State& st, Shape s, GemmVariant v) {
  const auto w = rnd(static_cast<size_t>(s.N) * s.K, 1), b = rnd(s.N, 2), xs = rnd(static_cast<size_t>(s.M) * s.K, 3);
  const size_t floats = gemm_packed_floats(s.N, s.K, v.isa, v.type);
  const size_t copies = std::max<size_t>(2, (64u << 20) / (floats * sizeof(float)));
  Buf packed = alloc(floats * copies);
  for (size_t c = 0; c < copies; ++c) gemm_pack(w.data(), b.data(), s.N, s.K, v.isa, packed.get() + c * floats, v.type);
  Buf x = alloc(static_cast<size_t>(s.M) * s.K), y = alloc(static_cast<size_t>(s.M) * s.N);
  std::copy(xs.begin(), xs.end(), x.get());
  size_t c = 0;
  for (auto _ : st) {
    const PackedGemm pw = gemm_packed(packed.get() + c * floats, s.N, s.K, v.isa, v.type);
    c = c + 1 == copies ? 0 : c + 1;
    v.run(pw, x.get(), s.M, s.K, y.get(), s.N, Epilogue::kBias, 0, s.N);
    benchmark::DoNotOptimize(y.get());
    benchmark::ClobberMemory();
  }
  set_counters(st, s, v.needs_avx512_bf16);
}

// bf16: oneDNN's bf16 matmul (bf16 source and weights, float32 bias and output). Its
// source is handed over already in bf16 (converted once, outside the loop), while ours
// rounds x inside every call: the comparison favours oneDNN.
void bm_onednn(benchmark::State& st, Shape s, bool bf16) {
  using namespace dnnl;
  using dt = memory::data_type;
  using tag = memory::format_tag;
  static engine eng(engine::kind::cpu, 0);
  stream strm(eng);
  const memory::dim M = s.M, N = s.N, K = s.K;
  const dt in = bf16 ? dt::bf16 : dt::f32;
  const memory::desc src_md({M, K}, in, tag::ab), dst_md({M, N}, dt::f32, tag::ab);
  const memory::desc bias_md({1, N}, dt::f32, tag::ab);
  const memory::desc w_any({K, N}, in, tag::any);
  const matmul::primitive_desc pd(matmul::desc(src_md, w_any, bias_md, dst_md), eng);
  const matmul prim(pd);
  auto w = rnd(static_cast<size_t>(N) * K, 1), b = rnd(N, 2), x = rnd(static_cast<size_t>(M) * K, 3);
  std::vector<float> y(static_cast<size_t>(M) * N);
  // nn.Linear's W [N,K] row-major is the [K,N] matrix with strides {1,K}: tag::ba.
  memory w_user({{K, N}, dt::f32, tag::ba}, eng, w.data());
  memory w_packed(pd.weights_desc(), eng);
  reorder(w_user, w_packed).execute(strm, w_user, w_packed);  // once, outside the loop (and to bf16)
  memory x_user({{M, K}, dt::f32, tag::ab}, eng, x.data()), src(src_md, eng);
  reorder(x_user, src).execute(strm, x_user, src);
  strm.wait();
  memory dst(dst_md, eng, y.data()), bias(bias_md, eng, b.data());
  const std::unordered_map<int, memory> args = {
      {DNNL_ARG_SRC, src}, {DNNL_ARG_WEIGHTS, w_packed}, {DNNL_ARG_BIAS, bias}, {DNNL_ARG_DST, dst}};
  for (auto _ : st) {
    prim.execute(strm, args);
    strm.wait();
    benchmark::ClobberMemory();
  }
  set_counters(st, s, bf16 && peak_bf16_gflops() > 0);
}

void bm_eigen(benchmark::State& st, Shape s, bool avx512) {
  const auto w = rnd(static_cast<size_t>(s.N) * s.K, 1), b = rnd(s.N, 2), x = rnd(static_cast<size_t>(s.M) * s.K, 3);
  std::vector<float> y(static_cast<size_t>(s.M) * s.N);
  for (auto _ : st) {
    (avx512 ? eigen_linear_avx512 : eigen_linear_avx2)(x.data(), w.data(), b.data(), y.data(), s.M, s.N, s.K);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  set_counters(st, s);
}

// Registered at static initialisation, so the binary's main (bench_main.cpp) needs
// no list of families.
const bool kRegistered = [] {
  std::set<std::string> done;  // the merge and a projection share 40x192x192 (bias or not)
  for (const Shape& s : base_gemm_shapes()) {
    const std::string base =
        "gemm/" + std::to_string(s.M) + "x" + std::to_string(s.K) + "x" + std::to_string(s.N) + "/";
    if (!done.insert(base).second) continue;
    for (const GemmVariant& v : gemm_variants()) {  // every listed variant this machine runs
      if (!v.supported()) continue;
      benchmark::RegisterBenchmark((base + std::string(v.name)).c_str(), bm_ours, s, v, Epilogue::kBias);
      // the fused GELU epilogue (the model's fc1 shapes), timed like the plain one
      benchmark::RegisterBenchmark((base + std::string(v.name) + "/gelu").c_str(), bm_ours, s, v, Epilogue::kBiasGelu);
      // cold: what a compiled model runs, per SIMD ISA and type (AVX2's bf16 vs f32 is
      // the weight-bytes question)
      if (v.isa != Isa::kScalar && &v == &gemm_variant(v.isa, v.type))
        benchmark::RegisterBenchmark((base + std::string(v.name) + "/cold").c_str(), bm_ours_cold, s, v);
    }
    benchmark::RegisterBenchmark((base + "onednn").c_str(), bm_onednn, s, false);
    benchmark::RegisterBenchmark((base + "onednn-bf16").c_str(), bm_onednn, s, true);
    benchmark::RegisterBenchmark((base + "eigen-avx2").c_str(), bm_eigen, s, false);
    if (isa_supported(Isa::kAvx512)) benchmark::RegisterBenchmark((base + "eigen-avx512").c_str(), bm_eigen, s, true);
  }
  return true;
}();

}  // namespace

}  // namespace imutext::bench
