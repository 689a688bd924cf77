#include "kernels/gemm/gemm.h"

#include <algorithm>
#include <cassert>
#include <cstring>

#include "kernels/activation/activation.h"
#include "kernels/common/registry.h"
#include "kernels/gemm/gemm_driver.h"

namespace imutext {

void gemm_ref(const GemmArgs& a) {
  for (int m = 0; m < a.M; ++m) {
    const float* xr = a.x + static_cast<int64_t>(m) * a.ldx;
    float* yr = a.y + static_cast<int64_t>(m) * a.ldy;
    for (int n = 0; n < a.N; ++n) {
      const float* wr = a.w + static_cast<int64_t>(n) * a.K;
      double acc = a.bias ? a.bias[n] : 0.0;
      for (int k = 0; k < a.K; ++k) acc += static_cast<double>(xr[k]) * wr[k];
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
    case GemmIsa::kScalar: return 8;
  }
  return 8;
}

size_t gemm_packed_floats(int N, int K, GemmIsa isa) {
  const size_t nr = gemm_nr(isa);
  const size_t panels = (static_cast<size_t>(N) + nr - 1) / nr;
  return panels * nr * (static_cast<size_t>(K) + 1);
}

void gemm_pack(const float* w, const float* bias, int N, int K, GemmIsa isa, float* dst) {
  const int nr = gemm_nr(isa);
  const int panels = (N + nr - 1) / nr;
  for (int p = 0; p < panels; ++p) {
    float* panel = dst + static_cast<size_t>(p) * nr * (K + 1);
    const int n0 = p * nr, cols = std::min(nr, N - n0);
    for (int j = 0; j < nr; ++j) panel[j] = (bias && j < cols) ? bias[n0 + j] : 0.f;
    float* pw = panel + nr;
    for (int k = 0; k < K; ++k) {
      for (int j = 0; j < cols; ++j) pw[j] = w[static_cast<size_t>(n0 + j) * K + k];
      for (int j = cols; j < nr; ++j) pw[j] = 0.f;
      pw += nr;
    }
  }
}

// ---------------------------------------------------------------------------------
// Scalar variant: the packed layout walked with plain loops (MR×8 tile, float
// accumulators like the SIMD variants) by the shared driver (gemm_driver.h). The
// portable path; not tuned.

namespace {

constexpr int kScalarMr = 4, kScalarNr = 8;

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
    for (int r = 0; r < MR; ++r) {
      float* yr = y + r * ldy;
      for (int j = 0; j < cols; ++j) {
        switch (e) {
          case Epilogue::kBias: yr[j] = acc[r][j]; break;
          case Epilogue::kBiasGelu: yr[j] = gelu_ref(acc[r][j]); break;
          case Epilogue::kBiasResidual: yr[j] += acc[r][j]; break;
        }
      }
    }
  }
};

constexpr GemmVariant kScalarVariants[] = {
    {"f32-gemm-4x8-scalar", GemmIsa::kScalar, kScalarMr, kScalarNr,
     detail::gemm_panels<ScalarTile, kScalarMr, kScalarNr>, true},
};

}  // namespace

namespace detail {
std::span<const GemmVariant> gemm_variants_scalar() { return kScalarVariants; }
}  // namespace detail

// ---------------------------------------------------------------------------------
// Variant table and dispatch.

std::span<const GemmVariant> gemm_variants() {
  return registry::join<GemmVariant>({IMUTEXT_ISA_TABLES(gemm_variants) detail::gemm_variants_scalar()});
}

const GemmVariant& gemm_variant(Isa isa) { return registry::variant_cached(gemm_variants(), isa, "gemm"); }

void gemm(const PackedGemm& w, const float* x, int M, int ldx, float* y, int ldy, Epilogue e, int n_begin, int n_end) {
  if (n_end < 0) n_end = w.N;
  assert(w.nr == gemm_nr(w.isa) && n_begin % w.nr == 0 && (n_end == w.N || n_end % w.nr == 0));
  assert(ldx >= w.K && n_end <= w.N && n_begin <= n_end);
  if (M <= 0 || n_begin >= n_end) return;
  gemm_variant(w.isa).run(w, x, M, ldx, y, ldy, e, n_begin, n_end);
}

}  // namespace imutext
