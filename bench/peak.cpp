#include "bench/peak.h"

#include <immintrin.h>

#include <algorithm>
#include <ctime>

#include "kernels/common/cpu.h"

namespace imutext::bench {
namespace {

// 16 chains × `iters` steps of acc = acc·a + b, i.e. 16 independent FMAs of
// `lanes` floats per step; the sum is returned so nothing is optimised away.
#define IMUTEXT_CHAINS(FMA, ADD)                             \
  for (int i = 0; i < 16; ++i) acc[i] = b;                   \
  for (long it = 0; it < iters; ++it)                        \
    for (int i = 0; i < 16; ++i) acc[i] = FMA(acc[i], a, b); \
  for (int i = 1; i < 16; ++i) acc[0] = ADD(acc[0], acc[i]);

__attribute__((target("avx512f"), noinline)) float run512(long iters) {
  const __m512 a = _mm512_set1_ps(0.999999f), b = _mm512_set1_ps(1e-7f);
  __m512 acc[16];
  IMUTEXT_CHAINS(_mm512_fmadd_ps, _mm512_add_ps)
  float f[16];
  _mm512_storeu_ps(f, acc[0]);
  return f[0];
}

__attribute__((noinline)) float run256(long iters) {
  const __m256 a = _mm256_set1_ps(0.999999f), b = _mm256_set1_ps(1e-7f);
  __m256 acc[16];
  IMUTEXT_CHAINS(_mm256_fmadd_ps, _mm256_add_ps)
  float f[8];
  _mm256_storeu_ps(f, acc[0]);
  return f[0];
}
__attribute__((target("avx512f,avx512bf16"), noinline)) float run_bf16(long iters) {
  const __m512bh a = (__m512bh)_mm512_set1_epi32(0x3F803F80), b = a;  // pairs of bf16 1.0
  __m512 acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = _mm512_setzero_ps();
  for (long it = 0; it < iters; ++it)
    for (int i = 0; i < 16; ++i) acc[i] = _mm512_dpbf16_ps(acc[i], a, b);
  for (int i = 1; i < 16; ++i) acc[0] = _mm512_add_ps(acc[0], acc[i]);
  float f[16];
  _mm512_storeu_ps(f, acc[0]);
  return f[0];
}
#undef IMUTEXT_CHAINS

volatile float g_sink;

// Best GFLOP/s of 15 runs of `run` (16 chains × iters instructions of `flops` each).
double measure(float (*run)(long), double flops) {
  const long iters = 4'000'000;  // 64M instructions, ~20–40 ms
  double best = 0;
  for (int rep = 0; rep < 15; ++rep) {
    // thread CPU time, like the benchmarks' counters: on a shared machine, time spent
    // descheduled must not count against the peak
    timespec t0, t1;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
    g_sink = run(iters);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t1);
    const double s = (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
    best = std::max(best, 16.0 * iters * flops / s / 1e9);
  }
  return best;
}

}  // namespace

double peak_gflops() {
  static const double peak =
      isa_supported(Isa::kAvx512) ? measure(run512, 16 * 2.0) : measure(run256, 8 * 2.0);  // lanes × (mul + add)
  return peak;
}

double peak_bf16_gflops() {
  static const double peak = has_avx512_bf16() ? measure(run_bf16, 16 * 2 * 2.0) : 0.0;  // lanes × pair × (mul + add)
  return peak;
}

const char* peak_isa() { return isa_supported(Isa::kAvx512) ? "avx512" : "avx2"; }

}  // namespace imutext::bench
