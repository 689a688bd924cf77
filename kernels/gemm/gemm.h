#pragma once
// GEMM family: y = x·Wᵀ + b (PyTorch nn.Linear layout, W is [N,K]) with the epilogues
// the model needs fused in: plain bias, bias then GELU, bias then residual add. Three
// types (XNNPACK's f32-gemm, bf16-gemm, qs8-gemm): float32, SPEC §10's bf16 (weights and
// activations rounded to bf16, exact products, float32 accumulation; bias and
// epilogue in float32) and SPEC §11's int8 (weights quantized per output channel once,
// activations per row at run time, exact int32 sums, then dequantized; bias and epilogue
// in float32).
//
//   gemm_ref                 the scalar oracle on unpacked weights (accumulates in double;
//                            kInt8: SPEC §11 bit for bit)
//   gemm_pack / gemm         the fast path: weights packed once at load, then one call per
//                            run of gemm_variant(packing's ISA)
//   gemm_variants()          every micro-kernel variant, for tests and benchmarks
//   gemm_variant(isa)        the one a compiled model runs for `isa`
#include <algorithm>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "kernels/common/cpu.h"
#include "kernels/common/names.h"

namespace imutext {

// GemmType (kF32, kBf16, kInt8): kernels/common/names.h, beside the parser of its names.
const char* gemm_type_name(GemmType t);  // "f32", "bf16", "i8"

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
  GemmType type = GemmType::kF32;
};

// Scalar reference: one dot product per output, accumulated in double so that it is
// the more accurate side of every comparison (for kBf16: of the bf16-rounded x and W,
// whose products are exact in double as in float). Kept for clarity, not speed.
// kInt8 is SPEC §11 in its order, float32 where it says so: i8_quantize_ref on every
// row of W and of x, the int32 dot product, float(acc)·(s_x·s_w), + bias, epilogue
// (gelu_ref). The optimised int8 variants reproduce it bit for bit except for GELU,
// whose vector form differs from gelu_ref as in float32.
void gemm_ref(const GemmArgs& a);

// SPEC §11 symmetric quantization of one vector v[0..K) (a row of W: its output channel;
// a row of x): a = max|v|; a = 0 gives scale 0 and q = 0, else scale a/127 and
// q[k] = clamp(rne(v[k]·(127/a)), −127, 127) (round half to even). Returns the scale.
// v must be finite (the model's activations are; a NaN or Inf row is out of contract),
// and a is 0 or at least 127/FLT_MAX ≈ 3.7e-37 (below it 127/a overflows and SPEC §11's
// formula has no value: 0·Inf).
float i8_quantize_ref(const float* v, int K, int8_t* q);
// A value kept out of the optimiser's reach: GCC contracts a·b + c into an FMA wherever
// the target has one (in ISO C++ mode too, and on every AArch64), and SPEC §11 rounds
// the dequantizing product before the bias is added. Applied to that product.
// T: float or a float vector, held in a vector register.
template <class T>
inline T i8_no_contract(T v) {
#if defined(__AVX512F__)
  __asm__("" : "+v"(v));
#elif defined(__x86_64__)
  __asm__("" : "+x"(v));
#elif defined(__aarch64__)
  __asm__("" : "+w"(v));
#elif defined(__GNUC__)
  __asm__("" : "+g"(v));
#endif
  return v;
}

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
//
// kBf16 packs the same panels with the weights as bf16 pairs along k, the layout
// vdpbf16ps multiplies (one 32-bit word = two k steps of one column):
//     bias[p·NR .. p·NR+NR)                         NR floats (float32, as above)
//     for q in 0..⌈K/2⌉:  for j in 0..NR:  bf16(W[p·NR+j, 2q]) | bf16(W[p·NR+j, 2q+1]) << 16
// (an odd K pads the last pair with a zero), so a panel is NR·(⌈K/2⌉+1) 4-byte words,
// counted as floats: half the weight bytes. Every ISA's bf16 variants read this layout.
//
// kInt8 packs SPEC §11's quantized weights (i8_quantize_ref per row of W) in groups of
// four k steps per column, the layout vpdpbusd and sdot multiply (one 32-bit word = four
// int8 of one column, byte i = k step 4g + i):
//     bias[p·NR .. p·NR+NR)                         NR floats
//     s_w[p·NR .. p·NR+NR)                          NR floats (the channels' scales)
//     colsum[p·NR .. p·NR+NR)                       NR int32: Σ_k q_w[n, k]
//     for g in 0..⌈K/4⌉:  for j in 0..NR:  q_w[p·NR+j, 4g .. 4g+4) as 4 bytes
// (zero past K and past N): NR·(⌈K/4⌉+3) words, a quarter of the float32 weight bytes.
// colsum serves the unsigned-by-signed dot products (vpdpbusd): they multiply q_x + 128
// and subtract 128·colsum, which is exact. Every ISA's int8 variants read this layout.
int gemm_nr(Isa isa);
size_t gemm_packed_floats(int N, int K, Isa isa, GemmType type = GemmType::kF32);
// `w` is [N,K] row-major (nn.Linear.weight), `bias` [N] or nullptr. `dst` holds
// gemm_packed_floats(N, K, isa, type) floats, 64-byte aligned, owned by the caller.
void gemm_pack(const float* w, const float* bias, int N, int K, Isa isa, float* dst, GemmType type = GemmType::kF32);

// What gemm() needs to know about a packed weight. Plain data; points into the
// caller's arena.
struct PackedGemm {
  const float* data = nullptr;
  int N = 0, K = 0;
  Isa isa = Isa::kScalar;
  int nr = 0;  // = gemm_nr(isa)
  GemmType type = GemmType::kF32;
};
inline PackedGemm gemm_packed(const float* data, int N, int K, Isa isa, GemmType type = GemmType::kF32) {
  return PackedGemm{data, N, K, isa, gemm_nr(isa), type};
}

// y[m, n] = epilogue(Σ_k x[m, k]·W[n, k] + b[n]) for m < M and n in [n_begin, n_end)
// (n_end = -1 means N). x is [M, ldx] with ldx ≥ K, y is [M, ldy]; only the columns
// [n_begin, n_end) of y are read (residual) or written. n_begin must be a multiple of
// w.nr, and so must n_end unless it is N: that is how the graph splits one GEMM across
// threads by output columns, each thread writing its own columns of the same y.
// x and y must not overlap. No allocation, no threads.
//
// Rows are independent, bit for bit: row m of y depends only on row m of x and W (each
// variant sums every output in one order, whatever M, the row blocks or the column
// range), so any subset of rows computes the same bits as the full call. Streaming
// relies on it: it encodes only a hop's new frames (model/drivers/stream.h).
//
// The leading dimensions make the model's reshapes pure views: the patch merge
// [L, D] → [L/2, 2D] is x with M = L/2, K = 2D, ldx = 2D over the same buffer, and
// the restore reshape [T/4, 4C] → [T, C] (base: [20,384] → [80,96]) is the same
// contiguous buffer read with another shape; a column block (the q of a fused qkv)
// is a pointer offset with the wider ld.
//
// A kBf16 call rounds x to bf16 once, into a stack buffer (kGemmBf16StackBytes; rows
// in chunks that fit it: every GEMM of the base window whose weights stream from
// memory is one chunk, so they stream once; small weights that stay in L1 may take
// smaller chunks, gemm_driver.h), then runs the tiles on the rounded rows (bf16 pairs, or on AVX2 and
// NEON the rounded values as floats: gemm_driver.h). A kInt8 call likewise quantizes x
// (the variant's `quantize`, into its I8Form) in chunks of rows of the same stack bytes.
void gemm(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int n_begin = 0,
          int n_end = -1);

// ---------------------------------------------------------------------------------
// Variants. Each is a register tile for one ISA, named like XNNPACK's kernels:
// "f32-gemm-12x32-avx512" = float, up to 12 rows by 32 columns per micro-kernel call,
// AVX-512. M is cut into near-equal blocks of at most MR rows (M = 20 runs as 2×10,
// not 12+8). gemm() runs gemm_variant(w.isa, w.type), the default variant of w.isa and
// w.type; tests and benchmarks iterate over all. bf16 variants are named
// "bf16-gemm-12x32-avx512bf16" (vdpbf16ps; needs AVX512-BF16) and
// "bf16-gemm-12x32-avx512" (widens the bf16 pairs to float32 and FMAs: any AVX-512),
// "bf16-gemm-5x16-avx2" and "bf16-gemm-4x16-neon" (the same widening), and
// "bf16-gemm-4x8-scalar": every ISA has a bf16 variant. The widening ones round each
// exact product into the float32 sum in turn; vdpbf16ps adds a pair's two products
// before one rounding and flushes denormals: they agree within the bf16 tolerance of
// tests/kernels/gemm/test_gemm.cpp, not bit for bit.
// int8 variants: "i8-gemm-12x32-avx512vnni" (vpdpbusd, u8 x), "i8-gemm-6x16-avx2vnni"
// (AVX-VNNI's VEX vpdpbusd on ymm), "i8-gemm-4x16-avx2" (vpmaddwd on int16), and
// "i8-gemm-4x16-neondot" (sdot), "i8-gemm-2x16-neon" (smull, addp, sadalp),
// "i8-gemm-4x8-scalar". Their int32 sums are exact, so all of them give gemm_ref's bits
// (with GELU, its vector form's). AVX-512 without AVX512-VNNI has no int8 variant:
// gemm_variant(kAvx512, kInt8) throws there (a model would run its int8 GEMMs as avx2).
using GemmFn = void (*)(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int n_begin,
                        int n_end);

// The int8 GEMM's activation rows, as its tiles read them: per row, word 0 is s_x (the
// float's bits), then ⌈K/4⌉ groups of four k steps in one of three forms:
//   kS8   4 int8 q_x in one word (byte i = k step 4g + i)            sdot, scalar
//   kU8   the same bytes as uint8 q_x + 128 (1…255)                   vpdpbusd
//   kS16  two words: int16 pairs (q_4g, q_4g+2), (q_4g+1, q_4g+3)     vpmaddwd (AVX2)
// past K the values are q = 0 (128 in kU8). i8_quantize_rows_ref writes every form; a
// variant's `quantize` (its vector form, bit for bit the same) writes its own.
enum class I8Form : uint8_t { kS8, kU8, kS16 };
inline int i8_row_words(int K, I8Form f) { return 1 + (f == I8Form::kS16 ? 2 : 1) * ((K + 3) / 4); }
// Quantizes `rows` rows of x (row stride ldx floats) with SPEC §11 into
// rows × i8_row_words(K, form) words at dst.
using I8QuantFn = void (*)(const float* x, int rows, int64_t ldx, int K, uint32_t* dst);
void i8_quantize_rows_ref(const float* x, int rows, int64_t ldx, int K, I8Form form, uint32_t* dst);
// SPEC §11's scale of a quantized row from its absolute maximum a: s_x = a/127 as the
// row's word 0, and 127/a returned for the q's (both 0 when a = 0: every q is 0). Every
// quantizer of rows (the reference's, each ISA's) takes it from here.
inline float i8_row_scale(float a, uint32_t& word0) {
  word0 = std::bit_cast<uint32_t>(a == 0.f ? 0.f : a / 127.f);
  return a == 0.f ? 0.f : 127.f / a;
}
// kInt8 on rows already quantized: q holds M rows in the variant's form, row stride ldq
// words (≥ i8_row_words(K, form)); otherwise gemm()'s contract. What `run` does after
// its quantizer, for a caller that quantizes once: a LayerNorm that writes quantized
// rows, or one quantization shared by the threads of a column split (each `run` call
// quantizes its x again). Same bits as `run` on the rows q was quantized from.
using GemmI8Fn = void (*)(const PackedGemm& w, const uint32_t* q, int M, int64_t ldq, float* y, int ldy, Epilogue e,
                          int n_begin, int n_end);
struct GemmVariant {
  std::string_view name;
  Isa isa;
  int mr, nr;
  GemmFn run;  // same contract as gemm(); w must be packed for `isa` and `type`
  bool is_default;
  GemmType type = GemmType::kF32;
  CpuExt needs = CpuExt::kNone;  // an extension on top of `isa` (AVX512-BF16, a dot product)
  I8QuantFn quantize = nullptr;  // kInt8: the activation quantizer `run` calls (form below)
  I8Form form = I8Form::kS8;
  GemmI8Fn run_quantized = nullptr;  // kInt8: `run` on rows `quantize` wrote
  bool supported() const { return isa_supported(isa) && has_ext(needs); }
};
std::span<const GemmVariant> gemm_variants();
// The variant of `isa` and `type` a compiled model runs: the supported one marked
// is_default, else the first supported one (bf16 on AVX-512 without AVX512-BF16: the
// widening variant). Throws std::invalid_argument naming the reason when none exists
// (an ISA this build has no code for: another architecture's).
const GemmVariant& gemm_variant(Isa isa, GemmType type = GemmType::kF32);

// The ISA a model's GEMMs of `type` run as on `isa`: `isa` itself where it has a
// supported variant of `type`, else the next narrower ISA of the same architecture that
// has one (int8 on AVX-512 without AVX512-VNNI runs the AVX2 variants, packed for
// them), else `isa` (gemm_variant then throws, naming what is missing). `all` is
// gemm_variants() but for tests.
Isa gemm_isa_for(Isa isa, GemmType type, std::span<const GemmVariant> all = gemm_variants());

// Bytes of stack a kBf16 call uses for its rounded activations as bf16 pairs (twice
// that as floats, the AVX2/NEON form: gemm_driver.h), and the largest K it takes (kInt8
// uses the same bytes for its quantized rows and takes the same K).
inline constexpr size_t kGemmBf16StackBytes = 64 * 1024;
inline constexpr int kGemmBf16MaxK = static_cast<int>(kGemmBf16StackBytes / sizeof(float));
// Rows of x a kInt8 call quantizes at a time into those bytes (at least one): its run
// and a caller that quantizes apart (the profile, model/graph/ops/linear.cpp) chunk alike.
inline int gemm_i8_chunk_rows(int K, I8Form form) {
  return std::max(1, static_cast<int>(kGemmBf16StackBytes / sizeof(uint32_t)) / i8_row_words(K, form));
}

namespace detail {
// The per-ISA variant tables, each defined in its own translation unit (gemm.cpp,
// gemm_avx2.cpp, gemm_avx512*.cpp, gemm_avx2vnni.cpp, gemm_neon*.cpp) and joined by gemm_variants(). Returning a table
// runs no ISA code; a variant's `run` may be called only when supported() is true.
std::span<const GemmVariant> gemm_variants_scalar();
std::span<const GemmVariant> gemm_variants_avx2();
std::span<const GemmVariant> gemm_variants_avx512();
std::span<const GemmVariant> gemm_variants_avx512bf16();
std::span<const GemmVariant> gemm_variants_neon();  // gemm_neon.cpp (AArch64)
// int8 units of their own flags: -mavx512vnni, -mavxvnni, -march=armv8.2-a+dotprod
std::span<const GemmVariant> gemm_variants_avx512vnni();
std::span<const GemmVariant> gemm_variants_avx2vnni();
std::span<const GemmVariant> gemm_variants_neondot();
std::span<const GemmVariant> gemm_variants_wasm();  // gemm_wasm.cpp (Emscripten)
}  // namespace detail

// The extension units this build compiles, each followed by a comma, joined before the
// ISA units (IMUTEXT_ISA_TABLES) and the scalar one.
#if IMUTEXT_ARCH_X86
#define IMUTEXT_GEMM_EXTENSION_TABLES \
  detail::gemm_variants_avx512bf16(), detail::gemm_variants_avx512vnni(), detail::gemm_variants_avx2vnni(),
#elif IMUTEXT_ARCH_ARM64
#define IMUTEXT_GEMM_EXTENSION_TABLES detail::gemm_variants_neondot(),
#else
#define IMUTEXT_GEMM_EXTENSION_TABLES
#endif

}  // namespace imutext
