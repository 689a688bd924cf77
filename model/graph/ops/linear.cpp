// kLinear: a GEMM split across the team (kernels/gemm).
#include <algorithm>
#include <chrono>

#include "model/graph/ops/ops.h"

namespace imutext::plan::ops {

namespace {
// An int8 GEMM with its activation quantization timed apart (profiling): the variant's
// quantizer into a stack buffer, then run_quantized on those rows, in chunks as the
// variant's own `run` does them; a row's output does not depend on the chunks, so the bits
// are `run`'s.
void gemm_i8_timed(const Op& o, const PackedGemm& w, const float* x, int M, float* y, int n_begin, int n_end,
                   double* quant_ms) {
  const GemmVariant& v = gemm_variant(w.isa, GemmType::kInt8);
  const int words = i8_row_words(w.K, v.form);
  alignas(64) uint32_t q[kGemmBf16StackBytes / sizeof(uint32_t)];
  const int chunk = gemm_i8_chunk_rows(w.K, v.form);
  for (int m0 = 0; m0 < M; m0 += chunk) {
    const int rows = std::min(chunk, M - m0);
    const auto t0 = std::chrono::steady_clock::now();
    v.quantize(x + static_cast<size_t>(m0) * o.ldx, rows, o.ldx, w.K, q);
    *quant_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    v.run_quantized(w, q, rows, words, y + static_cast<size_t>(m0) * o.ldy, o.ldy, o.epilogue, n_begin, n_end);
  }
}

void gemm_call(const Op& o, const PackedGemm& w, const float* x, int M, float* y, int n_begin, int n_end,
               double* quant_ms) {
  if (quant_ms && w.type == GemmType::kInt8) return gemm_i8_timed(o, w, x, M, y, n_begin, n_end, quant_ms);
  o.gemm(w, x, M, o.ldx, y, o.ldy, o.epilogue, n_begin, n_end);
}

// By rows when there are enough of them (every thread streams the whole panel set from
// L2), else by whole output panels.
void team_linear(const Op& o, const float* x, int M, float* y, int tid, int nt, int units, double* quant_ms) {
  const PackedGemm& w = o.w;
  if (M <= 0) return;
  if (nt == 1) return gemm_call(o, w, x, M, y, 0, w.N, quant_ms);
  if (M >= gemm_row_split(w.type) || o.frames) {  // by-frames GEMMs always split by rows (derive_frames)
    const team::Range r = op_rows(o, M, tid, nt, units);
    if (!r.empty())
      gemm_call(o, w, x + static_cast<size_t>(r.b) * o.ldx, r.e - r.b, y + static_cast<size_t>(r.b) * o.ldy, 0, w.N,
                quant_ms);
    return;
  }
  const int panels = (w.N + w.nr - 1) / w.nr;
  const team::Range p = team::share(panels, tid, nt);
  if (!p.empty()) gemm_call(o, w, x, M, y, p.b * w.nr, std::min(p.e * w.nr, w.N), quant_ms);
}
}  // namespace

void linear_run(const Op& o, const OpArgs& a) {
  team_linear(o, a.buf(o.io[LinearIo::x]) + o.x_off + a.row0 * o.ldx, a.M,
              a.buf(o.io[LinearIo::y]) + o.y_off + a.row0 * o.ldy, a.tid, a.nt, a.units, a.quant_ms);
}

double linear_flops(const Op& o, const Vars& v) { return 2.0 * o.M.at(v) * o.N * o.K; }

double linear_bytes(const Op& o, const Vars& v) {
  const double m = o.M.at(v);
  return o.weight_bytes() + 4.0 * (m * o.K + (o.epilogue == Epilogue::kBiasResidual ? m * o.N : 0));
}

size_t linear_unit_floats(const Op& o, int buf, size_t rows, size_t) {
  return rows * static_cast<size_t>(buf == o.io[LinearIo::x] ? o.ldx : o.ldy);
}

}  // namespace imutext::plan::ops
