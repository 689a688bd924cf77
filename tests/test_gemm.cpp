// GEMM family: every supported variant against gemm_ref, at the model's shapes and at
// the edges (M, N and K tails, strides, column splits, epilogues, no bias). (The vector
// erf / GELU of the epilogue is checked over floats in tests/test_activation.cpp.)
//
// Tolerance per output element (float accumulation against a double reference):
//   |y − ref| ≤ (K + 2)·ε·(Σ_k |x_k·w_k| + |b| + |y_in|) + a,   ε = FLT_EPSILON (2^-23)
// i.e. twice the textbook bound γ_{K+2} with unit roundoff 2^-24 (the +2 covers the
// bias add and the residual add; y_in is the residual, 0 otherwise), and a = 2e-6 for
// GELU (the vector GELU's own error, ≤ 1e-6, times its slope ≤ 1.13) else 0.
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/activation/activation.h"
#include "kernels/common/cpu.h"
#include "kernels/gemm/gemm.h"
#include "tests/gemm_shapes.h"
#include "tests/variant_test.h"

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

  Buffer packed = aligned_floats(gemm_packed_floats(c.N, c.K, v.isa));
  gemm_pack(w.data(), c.bias ? b.data() : nullptr, c.N, c.K, v.isa, packed.get());
  const PackedGemm pw = gemm_packed(packed.get(), c.N, c.K, v.isa);
  ASSERT_EQ(pw.nr, v.nr);

  std::vector<float> y = y0;
  v.run(pw, x.data(), c.M, ldx, y.data() + c.y_col0, ldy, c.e, c.n_begin, n_end);

  // Reference on the full column range, then compared only inside [n_begin, n_end).
  std::vector<float> ref = y0;
  GemmArgs a;
  a.M = c.M, a.N = c.N, a.K = c.K, a.x = x.data(), a.ldx = ldx, a.w = w.data();
  a.bias = c.bias ? b.data() : nullptr, a.y = ref.data() + c.y_col0, a.ldy = ldy, a.epilogue = c.e;
  gemm_ref(a);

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
        mag +=
            std::fabs(static_cast<double>(x[static_cast<size_t>(m) * ldx + k]) * w[static_cast<size_t>(n) * c.K + k]);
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
  int defaults[std::size(kAllIsas)] = {};
  for (const GemmVariant& v : gemm_variants()) {
    EXPECT_EQ(v.nr, gemm_nr(v.isa)) << v.name;
    EXPECT_NE(v.name.find(isa_name(v.isa)), std::string_view::npos) << v.name;
    EXPECT_EQ(v.name.substr(0, 9), "f32-gemm-") << v.name;
    defaults[static_cast<int>(v.isa)] += v.is_default;
  }
  for (Isa isa : kAllIsas) {
    EXPECT_EQ(defaults[static_cast<int>(isa)], isa_compiled(isa) ? 1 : 0) << isa_name(isa);
    if (!isa_compiled(isa)) {  // another architecture's ISA: no variant, and no silent fallback
      EXPECT_THROW(gemm_variant(isa), std::invalid_argument) << isa_name(isa);
      continue;
    }
    EXPECT_EQ(gemm_variant(isa).isa, isa);
    EXPECT_TRUE(gemm_variant(isa).is_default);
  }
  EXPECT_TRUE(isa_supported(best_isa()));
  std::printf("best_isa: %s\n", isa_name(best_isa()).data());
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

// Every variant of gemm_variants(); unsupported ISAs skip (tests/variant_test.h).
class Gemm : public VariantTest<GemmVariant> {};

// Every Linear of the base model (tests/gemm_shapes.h, shared with bench_gemm.cpp),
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
  Buffer p = aligned_floats(gemm_packed_floats(192, 192, v.isa));
  gemm_pack(w.data(), nullptr, 192, 192, v.isa, p.get());
  const PackedGemm pw = gemm_packed(p.get(), 192, 192, v.isa);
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
    Buffer p = aligned_floats(gemm_packed_floats(N, K, v.isa));
    gemm_pack(w.data(), b.data(), N, K, v.isa, p.get());
    const PackedGemm pw = gemm_packed(p.get(), N, K, v.isa);
    for (Epilogue e : kEpilogues) {
      std::vector<float> full = random_vec(M * N, 6), halves = full;
      v.run(pw, x.data(), M, K, full.data(), N, e, 0, N);
      v.run(pw, x.data(), M, K, halves.data(), N, e, 0, split);
      v.run(pw, x.data(), M, K, halves.data(), N, e, split, N);
      EXPECT_EQ(full, halves) << v.name << " N=" << N;
    }
  }
}

// gemm() runs gemm_variant(packing's ISA), the default variant of that ISA.
TEST_P(Gemm, DispatchRunsDefaultVariant) {
  const GemmVariant& v = GetParam();
  if (!v.is_default) GTEST_SKIP() << v.name << " is not its ISA's default";
  const int M = 20, N = 70, K = 30;
  const auto x = random_vec(M * K, 9), w = random_vec(N * K, 10), b = random_vec(N, 11);
  Buffer p = aligned_floats(gemm_packed_floats(N, K, v.isa));
  gemm_pack(w.data(), b.data(), N, K, v.isa, p.get());
  const PackedGemm pw = gemm_packed(p.get(), N, K, v.isa);
  std::vector<float> y1(M * N), y2(M * N);
  gemm(pw, x.data(), M, K, y1.data(), N, Epilogue::kBiasGelu);
  v.run(pw, x.data(), M, K, y2.data(), N, Epilogue::kBiasGelu, 0, N);
  EXPECT_EQ(y1, y2) << v.name;
}

INSTANTIATE_VARIANTS(Gemm, gemm_variants());

}  // namespace
}  // namespace imutext
