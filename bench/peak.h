#pragma once
// The machine's single-core FP32 FMA peak, measured once per benchmark process, so
// that every benchmark can report its share of it (counter `pct_peak`).
namespace imutext::bench {

// GFLOP/s of independent FMA chains (16 accumulators: enough to cover FMA latency ×
// throughput on every x86 core we know) in the widest supported vector width
// (zmm with AVX-512, else ymm). Best of 15 runs of ~30 ms thread CPU time. Computed on first call.
double peak_gflops();
const char* peak_isa();  // "avx512" or "avx2"
// The same for vdpbf16ps (AVX512-BF16): 2·32 flops per instruction (16 lanes × a pair of
// bf16 products added into float32), counted like the bf16 GEMM's 2·M·N·K; 0 when the
// CPU has no AVX512-BF16.
double peak_bf16_gflops();

}  // namespace imutext::bench
