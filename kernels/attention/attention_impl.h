#pragma once
// Templated bodies of the attention family on a register traits type V
// (kernels/common/vec.h), compiled once per ISA (attention_avx512.cpp,
// attention_avx2.cpp, attention.cpp for VecScalar). Everything lives in fixed-size
// stack buffers; nothing allocates.
//
// Window, self- and cross-attention share one row core (attend): per head the keys are
// transposed once into Kt[j / W][d][j % W] (blocks of one register of keys), so the
// logits of a query are a vector over keys, Σ_d q[d]·Kt[·][d][:] (broadcast-FMA, no
// horizontal reduction per key); the softmax runs on that logit vector in registers'
// width (softmax_passes, the row kernel of kernels/softmax/softmax_impl.h: on the
// logits still in registers when every key fits one chunk of kCh registers, else on
// S in memory); P·V is a
// vector over the head width, skipping keys whose weight is exactly 0. UGSA instead
// puts frames on the SIMD axis (6 keys only): W frames' rows of the [T·6, 3c] layout
// transposed into lanes (columns: in registers on AVX-512, gathers elsewhere),
// everything per frame in lanes (its softmax is across 6 registers, lane by lane, with
// the same exp_softmax), outputs transposed back into rows the same way.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>

#include "kernels/attention/attention.h"
#include "kernels/common/vec.h"
#include "kernels/softmax/softmax_impl.h"

namespace imutext::vec {

template <class V>
struct Attention {
  using R = typename V::R;
  static constexpr int W = V::W;
  static constexpr float kNegInf = -std::numeric_limits<float>::infinity();
  static constexpr int kCh = 4;  // register blocks per chunk (QK over keys, PV over d)
  static constexpr int kMaxKeysPad = (kAttnMaxKeys + 15) / 16 * 16;

  static int round_up(int n) { return (n + W - 1) / W * W; }

  // Kt in blocks of W keys: Kt[(b·dh + d)·W + l] = key(b·W + l)[d], key j at base +
  // off[j] for j < nk. off is padded to round_up(nk) with off[nk − 1]: a last block's
  // spare lanes hold copies of a real key (finite whenever the keys are, no stale stack
  // bits in the FMAs; their logits are replaced by −inf). In registers where the traits
  // can transpose (AVX-512, 16 keys × 16 d a step) whatever the block's count of real
  // keys: a block costs the same either way, while element by element it took W·dh
  // scalar loads and stores (window attention's 20 keys leave a block of 4;
  // bench/RESULTS.md); else element by element.
  static void transpose_keys(const float* base, int32_t* off, int nk, int dh, float* Kt) {
    if (nk == 0) return;
    const int nkp = round_up(nk);
    for (int j = nk; j < nkp; ++j) off[j] = off[nk - 1];
    for (int b = 0; b < nkp / W; ++b) {
      float* kb = Kt + b * dh * W;
      if constexpr (requires { V::transpose_rows(base, off, dh, kb); })
        columns(base, off + b * W, dh, kb);
      else
        for (int l = 0; l < W; ++l)
          for (int d = 0; d < dh; ++d) kb[d * W + l] = base[off[b * W + l] + d];
    }
  }

  // Query rows handled together. One row alone is a chain of dependent FMAs (Σ_d over
  // two accumulators for 20–32 keys, then Σ_j in P·V) and of horizontal reductions,
  // which leaves the FMA pipes mostly idle (bench/RESULTS.md, "Attention: denormals and
  // independent rows"). kRows rows give them kRows independent chains; AVX2 (16
  // registers) takes 2.
  static constexpr int kRows = W == 8 ? 2 : 4;

  // Calls f(std::integral_constant<int, NB>) for NB = nb ∈ [1, kCh]: the register
  // blocks of a chunk as a compile-time count, so that its loops unroll on constant
  // indices and the accumulators stay in registers (with a run-time count GCC kept
  // them in memory, a store and a load per FMA in P·V; bench/RESULTS.md).
  template <class F>
  static void with_blocks(int nb, F&& f) {
    static_assert(kCh == 4);
    switch (nb) {
      case 1: return f(std::integral_constant<int, 1>{});
      case 2: return f(std::integral_constant<int, 2>{});
      case 3: return f(std::integral_constant<int, 3>{});
      default: return f(std::integral_constant<int, 4>{});
    }
  }

  // f(std::true_type) or f(std::false_type): a run-time flag as a template argument.
  template <class F>
  static void with_flag(bool flag, F&& f) {
    if (flag)
      f(std::true_type{});
    else
      f(std::false_type{});
  }

  // acc[r][b] = Σ_d q_r[d]·Kt[·][d][:] for the NB key blocks from block c0 / W: the
  // logits' dot products, a vector over keys (broadcast-FMA, no horizontal reduction).
  template <int NR, int NB>
  static void dots(const float* const* q, const float* Kt, int dh, int c0, R (&acc)[NR][NB]) {
#pragma GCC unroll 4
    for (int r = 0; r < NR; ++r)
#pragma GCC unroll 4
      for (int b = 0; b < NB; ++b) acc[r][b] = V::zero();
    const float* kt = Kt + c0 * dh;  // key block c0 / W
    for (int d = 0; d < dh; ++d) {
      R k[NB];
#pragma GCC unroll 4
      for (int b = 0; b < NB; ++b) k[b] = V::load(kt + (b * dh + d) * W);
#pragma GCC unroll 4
      for (int r = 0; r < NR; ++r) {
        const R qd = V::set1(q[r][d]);
#pragma GCC unroll 4
        for (int b = 0; b < NB; ++b) acc[r][b] = V::fmadd(qd, k[b], acc[r][b]);
      }
    }
  }

  // The logits of keys [j0, j0 + W) of a row seeing nk keys: scale·dot + add[j] (add may
  // be null), −inf past nk.
  static R logit(R dot, R scale, const float* add, int j0, int nk) {
    const int rem = nk - j0;
    if (rem <= 0) return V::set1(kNegInf);
    const R a = add ? (rem >= W ? V::load(add + j0) : V::load_n(add + j0, rem)) : V::zero();
    const R v = V::fmadd(dot, scale, a);
    return rem >= W ? v : V::keep_n(v, rem, kNegInf);
  }

  // Logits of rows r < NR for keys [c0, c0 + NB·W) into S_r (scale·q_r·k_j + add_r[j],
  // −inf past nk[r]).
  template <int NR, int NB>
  static void logits(const float* const* q, const float* Kt, int dh, const int* nk, float scale,
                     const float* const* add, int c0, float* S) {
    R acc[NR][NB];
    dots<NR, NB>(q, Kt, dh, c0, acc);
    const R sc = V::set1(scale);
#pragma GCC unroll 4
    for (int r = 0; r < NR; ++r)
#pragma GCC unroll 4
      for (int b = 0; b < NB; ++b)
        V::store(S + r * kMaxKeysPad + c0 + b * W, logit(acc[r][b], sc, add[r], c0 + b * W, nk[r]));
  }

  // Whether a weight of the `live` keys of e (its first lanes; none when live ≤ 0) is
  // exactly 0: P·V then skips keys by weight (fmadd_nz). Both paths of attend ask it.
  static bool zero_weight(R e, int live) { return live > 0 && V::any_zero(live >= W ? e : V::keep_n(e, live, 1.f)); }

  // Keys of one chunk (NB·W ≥ every row's count; window attention always, text and
  // cross-attention mostly): the logits, their softmax and the zero-weight check of P·V
  // in registers, e into S_r and 1/Σe into inv. The operations and their order are
  // logits', softmax_rows' and attend's check on S, so the bits are the same as that
  // path's, without the store and reloads of S between them and with every loop's count
  // known (AVX-512 window attention 0.88–0.91× the time, cross-attention 0.79–0.93×;
  // bench/RESULTS.md). Returns whether some weight of a key j < nk_max is exactly 0.
  template <int NR, int NB>
  static bool logits_softmax(const float* const* q, const float* Kt, int dh, const int* nk, float scale,
                             const float* const* add, int nk_max, float* S, float* inv) {
    R acc[NR][NB];
    dots<NR, NB>(q, Kt, dh, 0, acc);
    const R sc = V::set1(scale);
#pragma GCC unroll 4
    for (int r = 0; r < NR; ++r)
#pragma GCC unroll 4
      for (int b = 0; b < NB; ++b) acc[r][b] = logit(acc[r][b], sc, add[r], b * W, nk[r]);
    bool zero = false;
    softmax_passes<V, NR>(
        NB, false, [&](int r, int b) { return acc[r][b]; },
        [&](int r, int b, R e) {
          V::store(S + r * kMaxKeysPad + b * W, e);
          zero |= zero_weight(e, nk_max - b * W);  // the keys P·V visits in this block
        },
        inv);
    return zero;
  }

  // out_r[d0, d0 + rem∧NB·W) = inv_r · Σ_{j < nk} e_rj v_j[d0, …), e_rj in S_r; NZ:
  // skipping keys whose e_rj is exactly 0 (otherwise there are none); FULL: rem ≥ NB·W,
  // no tail masks (AVX2: the masks' registers made GCC spill an accumulator).
  template <int NR, int NB, bool NZ, bool FULL, class ValFn>
  static void weighted_values(const float* S, int nk, ValFn value, int d0, int rem, const R* inv, float* const* out) {
    R acc[NR][NB];
#pragma GCC unroll 4
    for (int r = 0; r < NR; ++r)
#pragma GCC unroll 4
      for (int b = 0; b < NB; ++b) acc[r][b] = V::zero();
    for (int j = 0; j < nk; ++j) {
      const float* v = value(j) + d0;
      R vv[NB];
#pragma GCC unroll 4
      for (int b = 0; b < NB; ++b)
        vv[b] = FULL || rem - b * W >= W ? V::load(v + b * W) : V::load_n(v + b * W, rem - b * W);
#pragma GCC unroll 4
      for (int r = 0; r < NR; ++r) {
        const float p = S[r * kMaxKeysPad + j];
#pragma GCC unroll 4
        for (int b = 0; b < NB; ++b)
          acc[r][b] = NZ ? V::fmadd_nz(p, vv[b], acc[r][b]) : V::fmadd(V::set1(p), vv[b], acc[r][b]);
      }
    }
#pragma GCC unroll 4
    for (int r = 0; r < NR; ++r)
#pragma GCC unroll 4
      for (int b = 0; b < NB; ++b) {
        const int n = rem - b * W;
        const R o = V::mul(acc[r][b], inv[r]);
        if (FULL || n >= W)
          V::store(out[r] + d0 + b * W, o);
        else
          V::store_n(out[r] + d0 + b * W, o, n);
      }
  }

  // Rows r < NR against the same keys: logits scale·q_r·k_j + add_r[j] (add_r may be
  // null) for j < nk[r], softmax, out_r[0, dh) = Σ_j p_rj·v_j, a key whose weight is
  // exactly 0 contributing nothing (as in the references, even when v_j is not finite).
  // S: scratch of NR × kMaxKeysPad floats.
  template <int NR, class ValFn>
  static void attend(const float* const* q, const float* Kt, int dh, const int* nk, float scale,
                     const float* const* add, ValFn value, float* S, float* const* out) {
    int nk_max = 0;
    for (int r = 0; r < NR; ++r) nk_max = std::max(nk_max, nk[r]);
    const int nkp = round_up(nk_max);
    float invf[NR];
    bool zero = false;
    if (nkp > 0 && nkp <= kCh * W) {  // one chunk (no keys: the general path's zeros)
      with_blocks(nkp / W, [&](auto nb) {
        zero = logits_softmax<NR, decltype(nb)::value>(q, Kt, dh, nk, scale, add, nk_max, S, invf);
      });
    } else {
      for (int c0 = 0; c0 < nkp; c0 += kCh * W)
        with_blocks(std::min(kCh, (nkp - c0) / W),
                    [&](auto nb) { logits<NR, decltype(nb)::value>(q, Kt, dh, nk, scale, add, c0, S); });
      // softmax of each row over S_r[0, nkp) (kernels/softmax/softmax_impl.h): e stored,
      // the 1/Σe scale applied in P·V; every key excluded → zeros (as softmax_ref's).
      softmax_rows<V, NR>(S, kMaxKeysPad, nkp, invf);
      // Keys of weight exactly 0 are skipped (fmadd_nz, a compare per key and row). Most
      // row groups have none (an excluded key has weight 0: shifted windows' other
      // regions, causal and padded keys), and then a plain FMA is the same operation.
      for (int r = 0; r < NR; ++r)  // S_r is padded to nkp ≥ j0 + W: whole loads
        for (int j0 = 0; j0 < nk_max; j0 += W) zero |= zero_weight(V::load(S + r * kMaxKeysPad + j0), nk_max - j0);
    }
    R inv[NR];
    for (int r = 0; r < NR; ++r) inv[r] = V::set1(invf[r]);
    // out_r = inv_r · Σ_j e_rj v_j, a vector over d in chunks of kCh registers
    for (int d0 = 0; d0 < dh; d0 += kCh * W) {
      const int rem = dh - d0;
      with_blocks(std::min(kCh, (rem + W - 1) / W), [&](auto nb) {
        constexpr int NB = decltype(nb)::value;
        with_flag(zero, [&](auto nz) {
          with_flag(rem >= NB * W, [&](auto full) {
            weighted_values<NR, NB, decltype(nz)::value, decltype(full)::value>(S, nk_max, value, d0, rem, inv, out);
          });
        });
      });
    }
  }

  // Rows [0, n) through attend in groups of kRows, the tail one row at a time. row(i,
  // q, nk, add, out) fills row i's query, key count, additive row and output.
  template <class RowFn, class ValFn>
  static void attend_all(int n, const float* Kt, int dh, float scale, RowFn row, ValFn value, float* S) {
    const float* q[kRows];
    const float* add[kRows];
    float* out[kRows];
    int nk[kRows];
    int i = 0;
    for (; i + kRows <= n; i += kRows) {
      for (int r = 0; r < kRows; ++r) row(i + r, q[r], nk[r], add[r], out[r]);
      attend<kRows>(q, Kt, dh, nk, scale, add, value, S, out);
    }
    for (; i < n; ++i) {
      row(i, q[0], nk[0], add[0], out[0]);
      attend<1>(q, Kt, dh, nk, scale, add, value, S, out);
    }
  }

  static void window(const float* qkv, float* out, int L, int D, int heads, int I, int shift, const float* table,
                     int item_begin, int item_end) {
    const int dh = D / heads, nw = L / I, ld = 3 * D;
    const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(dh)));
    alignas(64) float Kt[kAttnMaxHeadDim * ((kAttnMaxWindow + 15) / 16 * 16)];
    alignas(64) float S[kRows * kMaxKeysPad];
    const float* vrow[kAttnMaxWindow];
    int tok[kAttnMaxWindow];
    alignas(64) int32_t off[(kAttnMaxWindow + 15) / 16 * 16];
    for (int item = item_begin; item < item_end; ++item) {
      const int h = item % heads, w = item / heads, w0 = w * I;
      // roll(x, −shift): token (w0 + j + shift) mod L, counted without a division
      for (int j = 0, t = (w0 + shift) % L; j < I; ++j, t = t + 1 == L ? 0 : t + 1) tok[j] = t;
      for (int j = 0; j < I; ++j) off[j] = tok[j] * ld;
      transpose_keys(qkv + D + h * dh, off, I, dh, Kt);
      for (int j = 0; j < I; ++j) vrow[j] = qkv + static_cast<int64_t>(tok[j]) * ld + 2 * D + h * dh;
      const float* tab = table + static_cast<int64_t>(h * nw + w) * I * I;
      attend_all(
          I, Kt, dh, scale,
          [&](int i, const float*& q, int& nk, const float*& add, float*& o) {
            q = qkv + static_cast<int64_t>(tok[i]) * ld + h * dh;
            nk = I;
            add = tab + i * I;
            o = out + static_cast<int64_t>(tok[i]) * D + h * dh;
          },
          [&](int j) { return vrow[j]; }, S);
    }
  }

  // The stack buffers of self- and cross-attention (up to kAttnMaxKeys keys): transposed
  // keys, logits, key offsets and the additive row of a key mask.
  struct KeyScratch {
    alignas(64) float Kt[kAttnMaxHeadDim * kMaxKeysPad];
    alignas(64) float S[kRows * kMaxKeysPad];
    alignas(64) float madd[kMaxKeysPad];
    alignas(64) int32_t off[kMaxKeysPad];
    // key_valid [n] (0 = padded) as an additive row (0 or −inf), or null for no mask.
    const float* mask(const uint8_t* key_valid, int n) {
      if (!key_valid) return nullptr;
      for (int j = 0; j < n; ++j) madd[j] = key_valid[j] ? 0.f : kNegInf;
      return madd;
    }
  };

  static void self(const float* qkv, int L, int w, int heads, bool causal, const uint8_t* key_valid, float* out,
                   int q_begin, int q_end) {
    const int dh = w / heads, ld = 3 * w;
    const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(dh)));
    KeyScratch ks;
    const float* add = ks.mask(key_valid, L);
    const int nk_all = causal ? q_end : L;  // keys any query of the range can see
    for (int h = 0; h < heads; ++h) {
      const float* vbase = qkv + 2 * w + h * dh;
      for (int j = 0; j < nk_all; ++j) ks.off[j] = j * ld;
      transpose_keys(qkv + w + h * dh, ks.off, nk_all, dh, ks.Kt);
      attend_all(
          q_end - q_begin, ks.Kt, dh, scale,
          [&](int r, const float*& q, int& nk, const float*& a, float*& o) {
            const int i = q_begin + r;
            q = qkv + static_cast<int64_t>(i) * ld + h * dh;
            nk = causal ? i + 1 : L;
            a = add;
            o = out + static_cast<int64_t>(i) * w + h * dh;
          },
          [&](int j) { return vbase + static_cast<int64_t>(j) * ld; }, ks.S);
    }
  }

  static void cross(const float* q, const float* kv, int T, int Nk, int C, int heads, const uint8_t* key_valid,
                    float* out, int t_begin, int t_end) {
    (void)T;
    const int dh = C / heads;
    const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(dh)));
    KeyScratch ks;
    const float* add = ks.mask(key_valid, Nk);
    for (int h = 0; h < heads; ++h) {
      const float* vbase = kv + C + h * dh;
      for (int j = 0; j < Nk; ++j) ks.off[j] = j * 2 * C;
      transpose_keys(kv + h * dh, ks.off, Nk, dh, ks.Kt);
      attend_all(
          t_end - t_begin, ks.Kt, dh, scale,
          [&](int r, const float*& qr, int& nk, const float*& a, float*& o) {
            const int t = t_begin + r;
            qr = q + static_cast<int64_t>(t) * C + h * dh;
            nk = Nk;
            a = add;
            o = out + static_cast<int64_t>(t) * C + h * dh;
          },
          [&](int j) { return vbase + static_cast<int64_t>(j) * 2 * C; }, ks.S);
    }
  }

  // out[d·W + l] = base[off[l] + d] for d < n: W rows of n floats as n vectors over
  // the rows. Traits with an in-register transpose (AVX-512) use it, W columns at a
  // time; the others gather.
  static void columns(const float* base, const int32_t* off, int n, float* out) {
    for (int d0 = 0; d0 < n; d0 += W) {
      const int m = std::min(W, n - d0);
      if constexpr (requires { V::transpose_rows(base, off, m, out); })
        V::transpose_rows(base + d0, off, m, out + d0 * W);
      else
        for (int d = 0; d < m; ++d) V::store(out + (d0 + d) * W, V::gather(base + d0 + d, off));
    }
  }

  // The inverse of columns: base[off[l] + d] = in[d·W + l] for d < n, l < rows.
  static void rows_from_columns(const float* in, int n, float* base, const int32_t* off, int rows) {
    for (int d0 = 0; d0 < n; d0 += W) {
      const int m = std::min(W, n - d0);
      if constexpr (requires { V::transpose_cols(in, m, base, off, rows); })
        V::transpose_cols(in + d0 * W, m, base + d0, off, rows);
      else
        for (int l = 0; l < rows; ++l)
          for (int d = 0; d < m; ++d) base[off[l] + d0 + d] = in[(d0 + d) * W + l];
    }
  }

  // UGSA: W frames per step in the lanes. Tail frames repeat the last frame of the
  // range (gathers stay in bounds) and are not written.
  static void ugsa(const float* qkv, const float* u, int T, int c, int heads, float* out, int t_begin, int t_end) {
    (void)T;
    const int dh = c / heads, ld = 3 * c, fstride = 6 * ld;
    const float sq = static_cast<float>(std::sqrt(static_cast<double>(dh)));
    alignas(64) int32_t fidx[W], uidx[W], ooff[W];
    alignas(64) float Kr[6 * kUgsaMaxHeadDim * W], Vr[6 * kUgsaMaxHeadDim * W];
    alignas(64) float ob[kUgsaMaxHeadDim * W], qr[kUgsaMaxHeadDim * W];
    for (int t0 = t_begin; t0 < t_end; t0 += W) {
      const int nt = std::min(W, t_end - t0);
      for (int l = 0; l < W; ++l) {
        const int t = std::min(t0 + l, t_end - 1);
        fidx[l] = t * fstride;
        uidx[l] = t * 6;
        ooff[l] = (t0 - t_begin + l) * 6 * c;  // frame t0 + l's output rows, from t_begin's
      }
      R sck[6];  // 1/(sqrt(dh)·u_k) per lane
      for (int k = 0; k < 6; ++k) {
        sck[k] = V::div(V::set1(1.f), V::mul(V::set1(sq), V::gather(u + k, uidx)));
      }
      for (int h = 0; h < heads; ++h) {
        for (int k = 0; k < 6; ++k) {
          columns(qkv + k * ld + c + h * dh, fidx, dh, Kr + k * dh * W);
          columns(qkv + k * ld + 2 * c + h * dh, fidx, dh, Vr + k * dh * W);
        }
        for (int jq = 0; jq < 6; ++jq) {
          R s[6];
          for (int k = 0; k < 6; ++k) s[k] = V::zero();
          columns(qkv + jq * ld + h * dh, fidx, dh, qr);
          for (int d = 0; d < dh; ++d) {
            const R qd = V::load(qr + d * W);
            for (int k = 0; k < 6; ++k) s[k] = V::fmadd(qd, V::load(Kr + (k * dh + d) * W), s[k]);
          }
          R m = V::set1(kNegInf);
          for (int k = 0; k < 6; ++k) {
            s[k] = V::mul(s[k], sck[k]);
            m = V::max(m, s[k]);
          }
          R sum = V::zero();
          for (int k = 0; k < 6; ++k) {
            s[k] = V::exp_softmax(V::sub(s[k], m));
            sum = V::add(sum, s[k]);
          }
          const R inv = V::div(V::set1(1.f), sum);
          for (int d = 0; d < dh; ++d) {
            R o = V::zero();
            for (int k = 0; k < 6; ++k) o = V::fmadd(s[k], V::load(Vr + (k * dh + d) * W), o);
            V::store(ob + d * W, V::mul(o, inv));
          }
          rows_from_columns(ob, dh, out + (static_cast<int64_t>(t_begin) * 6 + jq) * c + h * dh, ooff, nt);
        }
      }
    }
  }
};

}  // namespace imutext::vec
