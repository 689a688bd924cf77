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
#undef IMUTEXT_CHAINS

volatile float g_sink;

double measure() {
  const bool wide = isa_supported(Isa::kAvx512);
  const int lanes = wide ? 16 : 8;
  const long iters = 4'000'000;  // 64M FMA instructions, ~20–40 ms
  double best = 0;
  for (int rep = 0; rep < 15; ++rep) {
    // thread CPU time, like the benchmarks' counters: on a shared machine, time spent
    // descheduled must not count against the peak
    timespec t0, t1;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
    g_sink = wide ? run512(iters) : run256(iters);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t1);
    const double s = (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
    best = std::max(best, 16.0 * iters * lanes * 2.0 / s / 1e9);
  }
  return best;
}

}  // namespace

double peak_gflops() {
  static const double peak = measure();
  return peak;
}

const char* peak_isa() { return isa_supported(Isa::kAvx512) ? "avx512" : "avx2"; }

}  // namespace imutext::bench
