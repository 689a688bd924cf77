#pragma once
// GEMM family: y = x·Wᵀ + b (PyTorch nn.Linear layout, W is [N,K]) with the epilogues
// the model needs fused in: plain bias, bias then GELU, bias then residual add.
#include <cstdint>

namespace imutext {

enum class Epilogue : uint8_t {
  kBias,          // y = x·Wᵀ + b
  kBiasGelu,      // y = GELU(x·Wᵀ + b)
  kBiasResidual,  // y = y + x·Wᵀ + b  (y holds the residual stream on entry)
};

// Row-major operands with leading dimensions, so callers can address column blocks
// of a wider buffer (the qkv slices, the patch-merge pairs) without copies.
struct GemmArgs {
  int M = 0, N = 0, K = 0;
  const float* x = nullptr;  // [M, ldx]
  int ldx = 0;
  const float* w = nullptr;  // [N, K], row stride K
  const float* bias = nullptr;  // [N] or nullptr (no bias)
  float* y = nullptr;  // [M, ldy]
  int ldy = 0;
  Epilogue epilogue = Epilogue::kBias;
};

// Scalar reference: one dot product per output, accumulated in double so that it is
// the more accurate side of every comparison. Kept for clarity, not speed.
void gemm_ref(const GemmArgs& a);

}  // namespace imutext
