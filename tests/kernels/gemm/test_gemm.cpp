// GEMM family: every supported variant against gemm_ref, at the model's shapes and at
// the edges (M, N and K tails, strides, column splits, epilogues, no bias). (The vector
// erf / GELU of the epilogue is checked over floats in tests/kernels/activation/test_activation.cpp.)
// bf16 variants run the same cases against gemm_ref in bf16 mode (x and W rounded to
// bf16 the same way, products in double), with the same tolerance over the rounded
// operands: their products are exact, so only the float32 accumulation differs. The
// vdpbf16ps variant and the widening ones (AVX-512, AVX2, NEON, scalar) all meet it, so
// they agree with each other within twice it (they are not bit-identical: vdpbf16ps
// adds a pair's two products before rounding into the sum and flushes denormals, the
// widening variants round after each product).
//
// Tolerance per output element (float accumulation against a double reference):
//   |y − ref| ≤ (K + 2)·ε·(Σ_k |x_k·w_k| + |b| + |y_in|) + a,   ε = FLT_EPSILON (2^-23)
// i.e. twice the textbook bound γ_{K+2} with unit roundoff 2^-24 (the +2 covers the
// bias add and the residual add; y_in is the residual, 0 otherwise), and a = 2e-6 for
// GELU (the vector GELU's own error, ≤ 1e-6, times its slope ≤ 1.13) else 0.
#include <bit>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/activation/activation.h"
#include "kernels/common/bf16.h"
#include "kernels/common/cpu.h"
#include "kernels/gemm/gemm.h"
#include "tests/support/gemm_shapes.h"
#include "tests/support/variant_test.h"

namespace imutext {
namespace {

struct AlignedFree {
  void operator()(float* p) const { std::free(p); }
};
using Buffer = std::unique_ptr<float[], AlignedFree>;
Buffer aligned_floats(size_t n) {
  const size_t bytes = ((n * sizeof(float) + 63) / 64) * 64 + 64;
  return Buffer(static_cast<float*>(std::aligned_alloc(64, bytes)));
}

std::vector<float> random_vec(size_t n, uint32_t seed, float lo = -1.f, float hi = 1.f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> d(lo, hi);
  std::vector<float> v(n);
  for (float& f : v) f = d(rng);
  return v;
}

constexpr float kSentinel = 12345.5f;

// Weights packed for variant v (its ISA and type), 64-byte aligned.
struct Packed {
  Buffer buf;
  PackedGemm w;
};
Packed pack_for(const GemmVariant& v, const float* w, const float* b, int N, int K) {
  Packed p{aligned_floats(gemm_packed_floats(N, K, v.isa, v.type)), {}};
  gemm_pack(w, b, N, K, v.isa, p.buf.get(), v.type);
  p.w = gemm_packed(p.buf.get(), N, K, v.isa, v.type);
  return p;
}

struct Case {
  int M, N, K;
  int ldx = 0, ldy = 0;  // 0: K, N
  int y_col0 = 0;        // y block starts at this column of the wider y
  bool bias = true;
  Epilogue e = Epilogue::kBias;
  int n_begin = 0, n_end = -1;
};

std::string describe(const GemmVariant& v, const Case& c) {
  return std::string(v.name) + " M=" + std::to_string(c.M) + " N=" + std::to_string(c.N) + " K=" + std::to_string(c.K) +
         " ldx=" + std::to_string(c.ldx) + " ldy=" + std::to_string(c.ldy) +
         " e=" + std::to_string(static_cast<int>(c.e)) + (c.bias ? "" : " nobias") + " n=[" +
         std::to_string(c.n_begin) + "," + std::to_string(c.n_end) + ")";
}

// Runs `v` on case `c` and checks every element of the wide y: inside the block
// against gemm_ref with the tolerance above, outside unchanged.
void check(const GemmVariant& v, Case c, uint32_t seed = 1) {
  const int ldx = c.ldx ? c.ldx : c.K;
  const int ldy = c.ldy ? c.ldy : c.N + c.y_col0;
  const int n_end = c.n_end < 0 ? c.N : c.n_end;
  const auto x = random_vec(static_cast<size_t>(c.M) * ldx, seed);
  const auto w = random_vec(static_cast<size_t>(c.N) * c.K, seed + 1, -0.5f, 0.5f);
  const auto b = random_vec(c.N, seed + 2);
  const bool resid = c.e == Epilogue::kBiasResidual;
  std::vector<float> y0 = resid ? random_vec(static_cast<size_t>(c.M) * ldy, seed + 3, -2.f, 2.f)
                                : std::vector<float>(static_cast<size_t>(c.M) * ldy, kSentinel);

  const Packed packed = pack_for(v, w.data(), c.bias ? b.data() : nullptr, c.N, c.K);
  const PackedGemm& pw = packed.w;
  ASSERT_EQ(pw.nr, v.nr);

  std::vector<float> y = y0;
  v.run(pw, x.data(), c.M, ldx, y.data() + c.y_col0, ldy, c.e, c.n_begin, n_end);

  // Reference on the full column range, then compared only inside [n_begin, n_end).
  std::vector<float> ref = y0;
  GemmArgs a;
  a.M = c.M, a.N = c.N, a.K = c.K, a.x = x.data(), a.ldx = ldx, a.w = w.data();
  a.bias = c.bias ? b.data() : nullptr, a.y = ref.data() + c.y_col0, a.ldy = ldy, a.epilogue = c.e;
  a.type = v.type;
  gemm_ref(a);
  const auto in = [&](float f) { return static_cast<double>(v.type == GemmType::kBf16 ? bf16_round(f) : f); };

  const double eps = FLT_EPSILON;
  int bad = 0;
  for (int m = 0; m < c.M; ++m) {
    for (int j = 0; j < ldy; ++j) {
      const size_t i = static_cast<size_t>(m) * ldy + j;
      const int n = j - c.y_col0;
      if (n < c.n_begin || n >= n_end) {
        if (std::memcmp(&y[i], &y0[i], sizeof(float)) != 0 && ++bad <= 5)
          ADD_FAILURE() << describe(v, c) << ": wrote outside its block at m=" << m << " col=" << j;
        continue;
      }
      double mag = c.bias ? std::fabs(b[n]) : 0.0;
      for (int k = 0; k < c.K; ++k)
        mag += std::fabs(in(x[static_cast<size_t>(m) * ldx + k]) * in(w[static_cast<size_t>(n) * c.K + k]));
      if (resid) mag += std::fabs(y0[i]);
      const double tol = (c.K + 2) * eps * mag + (c.e == Epilogue::kBiasGelu ? 2e-6 : 0.0);
      const double err = std::fabs(static_cast<double>(y[i]) - ref[i]);
      if (!(err <= tol) && ++bad <= 5)
        ADD_FAILURE() << describe(v, c) << ": m=" << m << " n=" << n << " got " << y[i] << " ref " << ref[i] << " err "
                      << err << " tol " << tol;
    }
  }
  EXPECT_EQ(bad, 0) << describe(v, c);
}

constexpr Epilogue kEpilogues[] = {Epilogue::kBias, Epilogue::kBiasGelu, Epilogue::kBiasResidual};

TEST(GemmTable, VariantTableIsConsistent) {
  ASSERT_FALSE(gemm_variants().empty());
  int defaults[std::size(kAllIsas)][2] = {};
  for (const GemmVariant& v : gemm_variants()) {
    EXPECT_EQ(v.nr, gemm_nr(v.isa)) << v.name;
    EXPECT_NE(v.name.find(isa_name(v.isa)), std::string_view::npos) << v.name;
    EXPECT_EQ(v.name.substr(0, v.name.find('-')), gemm_type_name(v.type)) << v.name;
    EXPECT_EQ(v.name.ends_with("bf16"), v.needs_avx512_bf16) << v.name;
    defaults[static_cast<int>(v.isa)][static_cast<int>(v.type)] += v.is_default;
  }
  for (Isa isa : kAllIsas) {
    EXPECT_EQ(defaults[static_cast<int>(isa)][0], isa_compiled(isa) ? 1 : 0) << isa_name(isa);  // one f32 default
    if (!isa_compiled(isa)) {  // another architecture's ISA: no variant, and no silent fallback
      EXPECT_THROW(gemm_variant(isa), std::invalid_argument) << isa_name(isa);
      continue;
    }
    EXPECT_EQ(gemm_variant(isa).isa, isa);
    EXPECT_TRUE(gemm_variant(isa).is_default);
    if (!isa_supported(isa)) continue;
    // every ISA this machine runs has a bf16 GEMM of its own (no fallback to another ISA)
    EXPECT_EQ(gemm_variant(isa, GemmType::kBf16).isa, isa);
    EXPECT_EQ(gemm_variant(isa, GemmType::kBf16).type, GemmType::kBf16);
  }
  // bf16: scalar, AVX2 and NEON widen; on AVX-512 vdpbf16ps where the CPU has it, else
  // widening.
  EXPECT_EQ(gemm_variant(Isa::kScalar, GemmType::kBf16).name, "bf16-gemm-4x8-scalar");
  if (isa_supported(Isa::kAvx2)) EXPECT_EQ(gemm_variant(Isa::kAvx2, GemmType::kBf16).name, "bf16-gemm-5x16-avx2");
  if (isa_supported(Isa::kNeon)) EXPECT_EQ(gemm_variant(Isa::kNeon, GemmType::kBf16).name, "bf16-gemm-4x16-neon");
  if (isa_supported(Isa::kAvx512))
    EXPECT_EQ(gemm_variant(Isa::kAvx512, GemmType::kBf16).name,
              has_avx512_bf16() ? "bf16-gemm-12x32-avx512bf16" : "bf16-gemm-12x32-avx512");
  EXPECT_TRUE(isa_supported(best_isa()));
  std::printf("best_isa: %s, avx512_bf16: %s\n", isa_name(best_isa()).data(), has_avx512_bf16() ? "yes" : "no");
}

TEST(GemmTable, PackedLayout) {
  // bias at the head of each panel, then K-major columns, N tail zero-padded
  const int N = 5, K = 3;
  const float w[N * K] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
  const float b[N] = {-1, -2, -3, -4, -5};
  for (Isa isa : kAllIsas) {
    const int nr = gemm_nr(isa);
    ASSERT_EQ(gemm_packed_floats(N, K, isa), static_cast<size_t>(nr) * (K + 1));
    std::vector<float> p(gemm_packed_floats(N, K, isa), -99.f);
    gemm_pack(w, b, N, K, isa, p.data());
    for (int j = 0; j < nr; ++j) {
      EXPECT_EQ(p[j], j < N ? b[j] : 0.f);
      for (int k = 0; k < K; ++k) EXPECT_EQ(p[nr * (k + 1) + j], j < N ? w[j * K + k] : 0.f);
    }
  }
}

// bf16 panels: the bias in float32, then pairs along k (low half = even k), the odd
// K's last pair and the N tail zero.
TEST(GemmTable, PackedLayoutBf16) {
  const int N = 5, K = 3;
  const float w[N * K] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 1.00390625f};  // last: a tie, rounds to 1
  const float b[N] = {-1, -2, -3, -4, -5.001f};
  for (Isa isa : kAllIsas) {  // NR = 8 (scalar), 16 (AVX2, NEON), 32 (AVX-512)
    const int nr = gemm_nr(isa);
    ASSERT_EQ(gemm_packed_floats(N, K, isa, GemmType::kBf16), static_cast<size_t>(nr) * (2 + 1));
    std::vector<float> p(gemm_packed_floats(N, K, isa, GemmType::kBf16), -99.f);
    gemm_pack(w, b, N, K, isa, p.data(), GemmType::kBf16);
    const auto* words = reinterpret_cast<const uint32_t*>(p.data());
    for (int j = 0; j < nr; ++j) {
      EXPECT_EQ(p[j], j < N ? b[j] : 0.f);  // float32, not rounded
      const auto bits = [&](int k) -> uint32_t { return j < N && k < K ? bf16_bits(w[j * K + k]) : 0; };
      EXPECT_EQ(words[nr + j], bits(0) | bits(1) << 16) << j;
      EXPECT_EQ(words[2 * nr + j], bits(2)) << j;  // odd K: the high half is zero
    }
  }
  EXPECT_EQ(bf16_bits(1.00390625f), bf16_bits(1.f));                    // 1 + 2^-8: halfway, to even
  EXPECT_EQ(bf16_bits(1.01171875f), bf16_bits(1.015625f));              // 1 + 3·2^-8: halfway, to even (up)
  EXPECT_EQ(bf16_round(std::nextafter(1.00390625f, 2.f)), 1.0078125f);  // just above halfway: up
}

// Every variant of gemm_variants(); unsupported ISAs skip (tests/support/variant_test.h).
class Gemm : public VariantTest<GemmVariant> {};

// Every Linear of the base model (tests/support/gemm_shapes.h, shared with bench_gemm.cpp),
// kBias with the model's bias or none; each shape also runs the other two epilogues.
TEST_P(Gemm, BaseModelShapes) {
  const GemmVariant& v = GetParam();
  for (const GemmShape& s : base_gemm_shapes())
    for (Epilogue e : kEpilogues) check(v, {.M = s.M, .N = s.N, .K = s.K, .bias = s.bias, .e = e});
}

// The patch merge reads [80, 96] as [40, 192] through ldx: same numbers as a copy.
TEST_P(Gemm, MergeViewMatchesCopy) {
  const GemmVariant& v = GetParam();
  const auto x = random_vec(80 * 96, 7);
  const auto w = random_vec(192 * 192, 8);
  const Packed p = pack_for(v, w.data(), nullptr, 192, 192);
  const PackedGemm& pw = p.w;
  std::vector<float> copy(x), y1(40 * 192), y2(40 * 192);
  v.run(pw, x.data(), 40, 192, y1.data(), 192, Epilogue::kBias, 0, 192);
  v.run(pw, copy.data(), 40, 192, y2.data(), 192, Epilogue::kBias, 0, 192);
  EXPECT_EQ(y1, y2) << v.name;
}

TEST_P(Gemm, MTails) {
  const GemmVariant& v = GetParam();
  for (int M = 1; M <= v.mr + 1; ++M)
    for (Epilogue e : kEpilogues) check(v, {.M = M, .N = 72, .K = 37, .e = e});
  for (int M : {2 * v.mr - 1, 2 * v.mr + 1, 3 * v.mr + 2}) check(v, {.M = M, .N = 40, .K = 9});
}

TEST_P(Gemm, NTails) {
  const GemmVariant& v = GetParam();
  for (int N : {1, 2, 7, 8, 9, 15, 16, 17, 23, 31, 32, 33, 47, 48, 49, 63, 65, 100})
    for (Epilogue e : kEpilogues) check(v, {.M = 13, .N = N, .K = 19, .e = e});
}

TEST_P(Gemm, KEdges) {
  const GemmVariant& v = GetParam();
  for (int K : {1, 2, 3, 5, 17, 31, 255})
    for (Epilogue e : kEpilogues) check(v, {.M = 11, .N = 45, .K = K, .e = e});
}

TEST_P(Gemm, NoBias) {
  const GemmVariant& v = GetParam();
  for (Epilogue e : kEpilogues) check(v, {.M = 9, .N = 50, .K = 33, .bias = false, .e = e});
}

// Odd leading dimensions; y is a column block (offset 3) inside a wider buffer, and
// the columns outside it must stay untouched.
TEST_P(Gemm, StridesAndColumnBlocks) {
  const GemmVariant& v = GetParam();
  for (Epilogue e : kEpilogues) {
    check(v, {.M = 14, .N = 37, .K = 21, .ldx = 27, .ldy = 47, .y_col0 = 3, .e = e});
    check(v, {.M = 5, .N = 64, .K = 64, .ldx = 193, .ldy = 131, .y_col0 = 1, .e = e});
    // small weights: the vdpbf16ps variant rounds x in chunks of rows (gemm_driver.h), here
    // five, through a full and a narrow panel
    check(v, {.M = 100, .N = 45, .K = 64, .ldx = 67, .ldy = 50, .y_col0 = 2, .e = e});
  }
}

// A column split at a multiple of NR computes exactly what the full call does, and
// each half leaves the other's columns alone.
TEST_P(Gemm, ColumnSplitMatchesFullCall) {
  const GemmVariant& v = GetParam();
  for (int N : {138, 96, 1536, 33}) {
    const int M = 20, K = 40;
    const int split = ((N / 2 + v.nr - 1) / v.nr) * v.nr;
    check(v, {.M = M, .N = N, .K = K, .n_begin = 0, .n_end = split});
    check(v, {.M = M, .N = N, .K = K, .n_begin = split, .n_end = N});
    const auto x = random_vec(M * K, 3), w = random_vec(N * K, 4), b = random_vec(N, 5);
    const Packed p = pack_for(v, w.data(), b.data(), N, K);
    const PackedGemm& pw = p.w;
    for (Epilogue e : kEpilogues) {
      std::vector<float> full = random_vec(M * N, 6), halves = full;
      v.run(pw, x.data(), M, K, full.data(), N, e, 0, N);
      v.run(pw, x.data(), M, K, halves.data(), N, e, 0, split);
      v.run(pw, x.data(), M, K, halves.data(), N, e, split, N);
      EXPECT_EQ(full, halves) << v.name << " N=" << N;
    }
  }
}

// Rows are independent bit for bit (gemm.h): any run of rows, from 1 to past two tiles,
// starting anywhere, gives the bits the 80-row call gives for them, so a stream can
// encode a hop's new frames alone. Shapes with N tails of ≤ NR/2 columns (the half tiles)
// and without, every epilogue.
TEST_P(Gemm, RowsDoNotDependOnM) {
  const GemmVariant& v = GetParam();
  constexpr int kRows = 80;
  for (auto [N, K] : {std::pair{72, 128}, {48, 16}, {16, 64}, {138, 96}, {128, 72}, {40, 9}}) {
    const auto x = random_vec(static_cast<size_t>(kRows) * K, 21), w = random_vec(static_cast<size_t>(N) * K, 22);
    const auto b = random_vec(N, 23), y0 = random_vec(static_cast<size_t>(kRows) * N, 24);
    const Packed p = pack_for(v, w.data(), b.data(), N, K);
    for (Epilogue e : kEpilogues) {
      std::vector<float> full = y0;
      v.run(p.w, x.data(), kRows, K, full.data(), N, e, 0, N);
      for (int M = 1; M <= 2 * v.mr + 3; ++M)
        for (int m0 : {0, 1, kRows - M}) {
          std::vector<float> part = y0;
          const size_t at = static_cast<size_t>(m0) * N;
          v.run(p.w, x.data() + static_cast<size_t>(m0) * K, M, K, part.data() + at, N, e, 0, N);
          EXPECT_EQ(std::memcmp(part.data() + at, full.data() + at, static_cast<size_t>(M) * N * sizeof(float)), 0)
              << v.name << " N=" << N << " K=" << K << " e=" << static_cast<int>(e) << ": rows [" << m0 << ", "
              << m0 + M << ") alone differ from the same rows of the 80-row call";
        }
    }
  }
}

// gemm() runs gemm_variant(packing's ISA and type), the default variant of those.
TEST_P(Gemm, DispatchRunsDefaultVariant) {
  const GemmVariant& v = GetParam();
  if (gemm_variant(v.isa, v.type).name != v.name) GTEST_SKIP() << v.name << " is not what its ISA and type run here";
  const int M = 20, N = 70, K = 30;
  const auto x = random_vec(M * K, 9), w = random_vec(N * K, 10), b = random_vec(N, 11);
  const Packed p = pack_for(v, w.data(), b.data(), N, K);
  const PackedGemm& pw = p.w;
  std::vector<float> y1(M * N), y2(M * N);
  gemm(pw, x.data(), M, K, y1.data(), N, Epilogue::kBiasGelu);
  v.run(pw, x.data(), M, K, y2.data(), N, Epilogue::kBiasGelu, 0, N);
  EXPECT_EQ(y1, y2) << v.name;
}

// A bf16 variant rounds x to bf16 exactly as kernels/common/bf16.h does (K = 1, W = 1:
// y = bf16(x)): 2^16 random bit patterns of every exponent, the halfway cases around
// 1, ±Inf and NaN; denormal inputs are left out (vcvtne2ps2bf16 flushes them to zero).
class Bf16Gemm : public VariantTest<GemmVariant> {};
std::vector<GemmVariant> bf16_variants() {
  std::vector<GemmVariant> r;
  for (const GemmVariant& v : gemm_variants())
    if (v.type == GemmType::kBf16) r.push_back(v);
  return r;
}

TEST_P(Bf16Gemm, RoundsActivationsToNearestEven) {
  const GemmVariant& v = GetParam();
  std::vector<float> x;
  std::mt19937 rng(5);
  while (x.size() < 65536) {
    const float f = std::bit_cast<float>(static_cast<uint32_t>(rng()));
    if (std::fabs(f) >= FLT_MIN || f == 0.f || std::isnan(f)) x.push_back(f);
  }
  for (float f : {1.00390625f, 1.01171875f, std::nextafter(1.00390625f, 2.f), -1.00390625f, 3.3895314e38f, INFINITY,
                  -INFINITY, NAN})
    x.push_back(f);
  const int M = static_cast<int>(x.size());
  const float one = 1.f;
  const Packed p = pack_for(v, &one, nullptr, 1, 1);
  std::vector<float> y(M);
  v.run(p.w, x.data(), M, 1, y.data(), 1, Epilogue::kBias, 0, 1);
  int bad = 0;
  for (int m = 0; m < M; ++m) {
    const float want = bf16_round(x[m]);
    const bool same =
        std::isnan(want) ? std::isnan(y[m]) : std::bit_cast<uint32_t>(y[m]) == std::bit_cast<uint32_t>(want);
    if (!same && ++bad <= 5) ADD_FAILURE() << v.name << ": x=" << x[m] << " got " << y[m] << " want " << want;
  }
  EXPECT_EQ(bad, 0);
}

// Hand-computed: 1 + 2^-9 rounds to 1 in bf16, so x·w with either operand 1 + 2^-9
// and the other 1 is exactly 1 (float32 would give 1.00195), and the bias keeps its
// float32 digits (0.25 + 2^-12 would be 0.25 in bf16); every sum here is exact.
TEST_P(Bf16Gemm, RoundsWeightsAndActivationsNotBias) {
  const GemmVariant& v = GetParam();
  const float x[2] = {1.001953125f, 1.f}, w[2] = {1.f, 1.001953125f}, b = 0.250244140625f;
  const Packed p = pack_for(v, w, &b, 1, 2);
  float y = 0;
  v.run(p.w, x, 1, 2, &y, 1, Epilogue::kBias, 0, 1);
  EXPECT_EQ(y, 2.250244140625f) << v.name;
}

INSTANTIATE_VARIANTS(Gemm, gemm_variants());
INSTANTIATE_VARIANTS(Bf16Gemm, bf16_variants());

}  // namespace
}  // namespace imutext
