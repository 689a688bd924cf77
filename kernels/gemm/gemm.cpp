#include "kernels/gemm/gemm.h"

#include <algorithm>
#include <cassert>
#include <cstring>
#include <stdexcept>
#include <string>

#include "kernels/activation/activation.h"
#include "kernels/common/bf16.h"
#include "kernels/common/registry.h"
#include "kernels/gemm/gemm_driver.h"

namespace imutext {

const char* gemm_type_name(GemmType t) { return t == GemmType::kBf16 ? "bf16" : "f32"; }

void gemm_ref(const GemmArgs& a) {
  const bool bf16 = a.type == GemmType::kBf16;
  const auto in = [bf16](float v) { return static_cast<double>(bf16 ? bf16_round(v) : v); };
  for (int m = 0; m < a.M; ++m) {
    const float* xr = a.x + static_cast<int64_t>(m) * a.ldx;
    float* yr = a.y + static_cast<int64_t>(m) * a.ldy;
    for (int n = 0; n < a.N; ++n) {
      const float* wr = a.w + static_cast<int64_t>(n) * a.K;
      double acc = a.bias ? a.bias[n] : 0.0;
      for (int k = 0; k < a.K; ++k) acc += in(xr[k]) * in(wr[k]);
      const float v = static_cast<float>(acc);
      switch (a.epilogue) {
        case Epilogue::kBias: yr[n] = v; break;
        case Epilogue::kBiasGelu: yr[n] = gelu_ref(v); break;
        case Epilogue::kBiasResidual: yr[n] += v; break;
      }
    }
  }
}

// ---------------------------------------------------------------------------------
// Packing (shared by every ISA; only NR differs).

int gemm_nr(GemmIsa isa) {
  switch (isa) {
    case GemmIsa::kAvx512: return 32;  // two zmm per row
    case GemmIsa::kAvx2: return 16;    // two ymm per row
    case GemmIsa::kNeon: return 16;    // four q registers per row (gemm_neon.cpp)
    case GemmIsa::kWasm: return 8;     // two v128 per row (gemm_wasm.cpp)
    case GemmIsa::kScalar: return 8;
  }
  return 8;
}

// k steps a panel holds: K floats, or ⌈K/2⌉ bf16 pairs.
int panel_steps(int K, GemmType type) { return type == GemmType::kBf16 ? (K + 1) / 2 : K; }

size_t gemm_packed_floats(int N, int K, GemmIsa isa, GemmType type) {
  const size_t nr = gemm_nr(isa);
  const size_t panels = (static_cast<size_t>(N) + nr - 1) / nr;
  return panels * nr * (static_cast<size_t>(panel_steps(K, type)) + 1);
}

void gemm_pack(const float* w, const float* bias, int N, int K, GemmIsa isa, float* dst, GemmType type) {
  const int nr = gemm_nr(isa), steps = panel_steps(K, type);
  const int panels = (N + nr - 1) / nr;
  for (int p = 0; p < panels; ++p) {
    float* panel = dst + static_cast<size_t>(p) * nr * (steps + 1);
    const int n0 = p * nr, cols = std::min(nr, N - n0);
    for (int j = 0; j < nr; ++j) panel[j] = (bias && j < cols) ? bias[n0 + j] : 0.f;
    float* pw = panel + nr;
    // W[n0 + j, k], zero past N and past K (the odd-K pair)
    const auto at = [&](int j, int k) { return j < cols && k < K ? w[static_cast<size_t>(n0 + j) * K + k] : 0.f; };
    for (int s = 0; s < steps; ++s, pw += nr)
      for (int j = 0; j < nr; ++j) {
        if (type == GemmType::kF32)
          pw[j] = at(j, s);
        else
          reinterpret_cast<uint32_t*>(pw)[j] = bf16_pair(at(j, 2 * s), at(j, 2 * s + 1));
      }
  }
}

// ---------------------------------------------------------------------------------
// Scalar variant: the packed layout walked with plain loops (MR×8 tile, float
// accumulators like the SIMD variants) by the shared driver (gemm_driver.h). The
// portable path; not tuned.

namespace {

constexpr int kScalarMr = 4, kScalarNr = 8;

// y[r, 0..cols) (op)= epilogue(acc[r, ·]) for a rows × kScalarNr tile.
void epilogue_scalar(const float* acc, int rows, float* y, int64_t ldy, Epilogue e, int cols) {
  for (int r = 0; r < rows; ++r) {
    float* yr = y + r * ldy;
    const float* a = acc + r * kScalarNr;
    for (int j = 0; j < cols; ++j) {
      switch (e) {
        case Epilogue::kBias: yr[j] = a[j]; break;
        case Epilogue::kBiasGelu: yr[j] = gelu_ref(a[j]); break;
        case Epilogue::kBiasResidual: yr[j] += a[j]; break;
      }
    }
  }
}

template <int MR, int NV, bool /*PF: unused*/>
struct ScalarTile {
  static void run(int K, const float* x, int64_t ldx, const float* panel, float* y, int64_t ldy, Epilogue e, int cols) {
    float acc[MR][kScalarNr];
    for (int r = 0; r < MR; ++r)
      for (int j = 0; j < kScalarNr; ++j) acc[r][j] = panel[j];
    const float* pw = panel + kScalarNr;
    for (int k = 0; k < K; ++k, pw += kScalarNr)
      for (int r = 0; r < MR; ++r) {
        const float xv = x[r * ldx + k];
        for (int j = 0; j < NV * kScalarNr / 2; ++j) acc[r][j] += xv * pw[j];
      }
    epilogue_scalar(&acc[0][0], MR, y, ldy, e, cols);
  }
};

// The same tile on bf16 pairs (kernels/gemm/gemm.h): both halves widened to float,
// each product exact, accumulated in float32 (the low k first, as the AVX-512
// widening variant does).
template <int MR, int NV, bool /*PF: unused*/>
struct ScalarBf16Tile {
  static void run(int pairs, const uint32_t* x, int64_t ldx, const float* panel, float* y, int64_t ldy, Epilogue e,
                  int cols) {
    float acc[MR][kScalarNr];
    for (int r = 0; r < MR; ++r)
      for (int j = 0; j < kScalarNr; ++j) acc[r][j] = panel[j];
    const uint32_t* pw = reinterpret_cast<const uint32_t*>(panel + kScalarNr);
    const auto lo = [](uint32_t u) { return bf16_to_float(static_cast<uint16_t>(u)); };
    const auto hi = [](uint32_t u) { return bf16_to_float(static_cast<uint16_t>(u >> 16)); };
    for (int q = 0; q < pairs; ++q, pw += kScalarNr)
      for (int r = 0; r < MR; ++r) {
        const uint32_t xv = x[r * ldx + q];
        for (int j = 0; j < NV * kScalarNr / 2; ++j) {
          acc[r][j] += lo(xv) * lo(pw[j]);
          acc[r][j] += hi(xv) * hi(pw[j]);
        }
      }
    epilogue_scalar(&acc[0][0], MR, y, ldy, e, cols);
  }
};

constexpr GemmVariant kScalarVariants[] = {
    {"f32-gemm-4x8-scalar", GemmIsa::kScalar, kScalarMr, kScalarNr,
     detail::gemm_panels<ScalarTile, kScalarMr, kScalarNr>, true},
    {"bf16-gemm-4x8-scalar", GemmIsa::kScalar, kScalarMr, kScalarNr,
     detail::gemm_panels_bf16<ScalarBf16Tile, kScalarMr, kScalarNr, false, detail::bf16_round_rows_scalar>, true,
     GemmType::kBf16},
};

}  // namespace

namespace detail {
std::span<const GemmVariant> gemm_variants_scalar() { return kScalarVariants; }

void bf16_round_rows_scalar(const float* x, int rows, int64_t ldx, int K, uint16_t* dst) {
  const int width = 2 * ((K + 1) / 2);
  for (int r = 0; r < rows; ++r, x += ldx, dst += width)
    for (int k = 0; k < width; ++k) dst[k] = k < K ? bf16_bits(x[k]) : 0;
}
}  // namespace detail

// ---------------------------------------------------------------------------------
// Variant table and dispatch.

std::span<const GemmVariant> gemm_variants() {
#if IMUTEXT_ARCH_X86
  return registry::join<GemmVariant>(
      {detail::gemm_variants_avx512bf16(), IMUTEXT_ISA_TABLES(gemm_variants) detail::gemm_variants_scalar()});
#else
  return registry::join<GemmVariant>({IMUTEXT_ISA_TABLES(gemm_variants) detail::gemm_variants_scalar()});
#endif
}

namespace {
const GemmVariant* find_gemm(Isa isa, GemmType type) {
  const GemmVariant* first = nullptr;
  for (const GemmVariant& v : gemm_variants()) {
    if (v.isa != isa || v.type != type || !v.supported()) continue;
    if (v.is_default) return &v;
    if (!first) first = &v;
  }
  return first;
}
}  // namespace

const GemmVariant& gemm_variant(Isa isa, GemmType type) {
  // Resolved once per (ISA, type): gemm() calls this per call.
  static const auto table = [] {
    std::array<std::array<const GemmVariant*, 2>, std::size(kAllIsas)> t{};
    for (Isa i : kAllIsas)
      for (GemmType ty : {GemmType::kF32, GemmType::kBf16})
        t[static_cast<int>(i)][static_cast<int>(ty)] = find_gemm(i, ty);
    return t;
  }();
  if (const GemmVariant* v = table[static_cast<int>(isa)][static_cast<int>(type)]) return *v;
  throw std::invalid_argument(std::string("imutext: no ") + gemm_type_name(type) + " GEMM variant for " +
                              std::string(isa_name(isa)) + " runs on this machine");
}

void gemm(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int n_begin, int n_end) {
  if (n_end < 0) n_end = w.N;
  assert(w.nr == gemm_nr(w.isa) && n_begin % w.nr == 0 && (n_end == w.N || n_end % w.nr == 0));
  assert(ldx >= w.K && n_end <= w.N && n_begin <= n_end);
  assert(w.type == GemmType::kF32 || w.K <= kGemmBf16MaxK);
  if (M <= 0 || n_begin >= n_end) return;
  gemm_variant(w.isa, w.type).run(w, x, M, ldx, y, ldy, e, n_begin, n_end);
}

}  // namespace imutext
