// main of imutext_bench_kernels: every bench/bench_*.cpp registers its benchmarks at
// static initialisation. Single thread everywhere (oneDNN's OpenMP runtime, Eigen),
// then the FMA peak that the pct_peak counters divide by, then the benchmarks.
#include <omp.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include <Eigen/Core>
#include <benchmark/benchmark.h>

#include "bench/peak.h"

int main(int argc, char** argv) {
  setenv("OMP_NUM_THREADS", "1", 1);
  omp_set_num_threads(1);
  Eigen::setNbThreads(1);
  const double peak = imutext::bench::peak_gflops();
  std::printf("FP32 FMA peak (single core, %s): %.1f GFLOP/s\n", imutext::bench::peak_isa(), peak);
  benchmark::AddCustomContext("fma_peak_gflops", std::to_string(peak));
  if (const double bf = imutext::bench::peak_bf16_gflops(); bf > 0) {
    std::printf("BF16 dot peak (single core, vdpbf16ps): %.1f GFLOP/s\n", bf);
    benchmark::AddCustomContext("bf16_peak_gflops", std::to_string(bf));
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
