#pragma once
// GEMM family: y = x·Wᵀ + b (PyTorch nn.Linear layout, W is [N,K]) with the epilogues
// the model needs fused in: plain bias, bias then GELU, bias then residual add.
//
//   gemm_ref                 the scalar oracle on unpacked weights (accumulates in double)
//   gemm_pack / gemm         the fast path: weights packed once at load, then one call per
//                            run of gemm_variant(packing's ISA)
//   gemm_variants()          every micro-kernel variant, for tests and benchmarks
//   gemm_variant(isa)        the one a compiled model runs for `isa`
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "kernels/common/cpu.h"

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
  const float* w = nullptr;     // [N, K], row stride K
  const float* bias = nullptr;  // [N] or nullptr (no bias)
  float* y = nullptr;           // [M, ldy]
  int ldy = 0;
  Epilogue epilogue = Epilogue::kBias;
};

// Scalar reference: one dot product per output, accumulated in double so that it is
// the more accurate side of every comparison. Kept for clarity, not speed.
void gemm_ref(const GemmArgs& a);

// ---------------------------------------------------------------------------------
// Packed weights.
//
// The columns of W (the output features) are cut into panels of NR = gemm_nr(isa)
// columns. Panel p holds, in this order,
//     bias[p·NR .. p·NR+NR)                         NR floats (zeros when no bias)
//     for k in 0..K:  W[p·NR .. p·NR+NR, k]         K·NR floats, K-major
// so the micro-kernel reads one panel front to back. Columns past N are zero in
// both bias and weights, so a tail panel computes harmless zeros that are never
// stored. A panel is NR·(K+1) floats; with dst 64-byte aligned every panel of the
// AVX-512 (NR = 32), AVX2 and NEON (NR = 16) layouts starts on a 64-byte boundary.
int gemm_nr(GemmIsa isa);
size_t gemm_packed_floats(int N, int K, GemmIsa isa);
// `w` is [N,K] row-major (nn.Linear.weight), `bias` [N] or nullptr. `dst` holds
// gemm_packed_floats(N, K, isa) floats, 64-byte aligned, owned by the caller.
void gemm_pack(const float* w, const float* bias, int N, int K, GemmIsa isa, float* dst);

// What gemm() needs to know about a packed weight. Plain data; points into the
// caller's arena.
struct PackedGemm {
  const float* data = nullptr;
  int N = 0, K = 0;
  GemmIsa isa = GemmIsa::kScalar;
  int nr = 0;  // = gemm_nr(isa)
};
inline PackedGemm gemm_packed(const float* data, int N, int K, GemmIsa isa) {
  return PackedGemm{data, N, K, isa, gemm_nr(isa)};
}

// y[m, n] = epilogue(Σ_k x[m, k]·W[n, k] + b[n]) for m < M and n in [n_begin, n_end)
// (n_end = -1 means N). x is [M, ldx] with ldx ≥ K, y is [M, ldy]; only the columns
// [n_begin, n_end) of y are read (residual) or written. n_begin must be a multiple of
// w.nr, and so must n_end unless it is N: that is how the graph splits one GEMM across
// threads by output columns, each thread writing its own columns of the same y.
// x and y must not overlap. No allocation, no threads.
//
// The leading dimensions make the model's reshapes pure views: the patch merge
// [L, D] → [L/2, 2D] is x with M = L/2, K = 2D, ldx = 2D over the same buffer, and
// the restore reshape [T/4, 4C] → [T, C] (base: [20,384] → [80,96]) is the same
// contiguous buffer read with another shape; a column block (the q of a fused qkv)
// is a pointer offset with the wider ld.
void gemm(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int n_begin = 0,
          int n_end = -1);

// ---------------------------------------------------------------------------------
// Variants. Each is a register tile for one ISA, named like XNNPACK's kernels:
// "f32-gemm-12x32-avx512" = float, up to 12 rows by 32 columns per micro-kernel call,
// AVX-512. M is cut into near-equal blocks of at most MR rows (M = 20 runs as 2×10,
// not 12+8). gemm() runs gemm_variant(w.isa), the default variant of w.isa; tests and
// benchmarks iterate over all.
using GemmFn = void (*)(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int n_begin,
                        int n_end);
struct GemmVariant {
  std::string_view name;
  GemmIsa isa;
  int mr, nr;
  GemmFn run;  // same contract as gemm(); w must be packed for `isa`
  bool is_default;
  bool supported() const { return isa_supported(isa); }
};
std::span<const GemmVariant> gemm_variants();
// The variant of `isa` a compiled model runs (kernels/common/registry.h).
const GemmVariant& gemm_variant(Isa isa);

namespace detail {
// The per-ISA variant tables, each defined in its own translation unit (gemm.cpp,
// gemm_avx2.cpp, gemm_avx512.cpp, gemm_neon.cpp) and joined by gemm_variants(). Returning a table runs
// no ISA code; a variant's `run` may be called only when supported() is true.
std::span<const GemmVariant> gemm_variants_scalar();
std::span<const GemmVariant> gemm_variants_avx2();
std::span<const GemmVariant> gemm_variants_avx512();
std::span<const GemmVariant> gemm_variants_neon();  // gemm_neon.cpp (AArch64)
}  // namespace detail

}  // namespace imutext
