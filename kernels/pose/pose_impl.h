#pragma once
// Templated bodies of the pose family (kernels/pose/pose.h), on a small traits type P below
// (PoseAvx512, PoseAvx2, PoseNeon, PoseWasm, PoseScalar). Included only by pose_avx512.cpp,
// pose_avx2.cpp, pose_neon.cpp, pose_wasm.cpp and pose.cpp (scalar); each traits type exists only
// under its unit's flags. vec.h's traits lack sqrt, division and double lanes, hence
// these. Nothing allocates.
//
// rot6d: W vectors at a time are transposed on the stack into six component registers,
// Gram–Schmidt runs lane-wise with the reference's operations in the reference's order
// (mul and add, no FMA; IEEE sqrt and division; max(‖v‖, 1e-12)), so each lane is the
// reference's result up to the FMAs the compiler puts in the reference; the nine outputs
// are transposed back. The tail pads
// with zero vectors (finite by the clamp) and stores only the lanes that exist.
//
// smooth: per block of W channels, a running sum over time in double (two registers of
// W/2 doubles), + x[t+half+1] − x[t−half] per step, divided by the window's count in
// double and rounded once to float, as the reference's double sum. Tail channels are
// masked loads/stores.
#if defined(__x86_64__)
#include <immintrin.h>
#elif defined(__aarch64__)
#include <arm_neon.h>
#elif defined(__wasm_simd128__)
#include <wasm_simd128.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace imutext::pose {

#if defined(__AVX512F__)
struct PoseAvx512 {
  using R = __m512;
  using D = __m512d;
  static constexpr int W = 16;
  static R load(const float* p) { return _mm512_load_ps(p); }  // stack buffers, aligned
  static void store(float* p, R v) { _mm512_store_ps(p, v); }
  static R set1(float f) { return _mm512_set1_ps(f); }
  static R add(R a, R b) { return _mm512_add_ps(a, b); }
  static R sub(R a, R b) { return _mm512_sub_ps(a, b); }
  static R mul(R a, R b) { return _mm512_mul_ps(a, b); }
  static R div(R a, R b) { return _mm512_div_ps(a, b); }
  static R sqrt(R a) { return _mm512_sqrt_ps(a); }
  static R max(R a, R b) { return _mm512_max_ps(a, b); }
  static __mmask16 mask(int n) { return static_cast<__mmask16>((1u << n) - 1u); }
  // Lanes [0, n) of p widened to double: lanes 0–7 in lo, 8–15 in hi; the rest 0.
  static void load_d(const float* p, int n, D& lo, D& hi) {
    const R v = n == W ? _mm512_loadu_ps(p) : _mm512_maskz_loadu_ps(mask(n), p);
    lo = _mm512_cvtps_pd(_mm512_castps512_ps256(v));
    hi = _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(v), 1)));
  }
  static D dzero() { return _mm512_setzero_pd(); }
  static D dadd(D a, D b) { return _mm512_add_pd(a, b); }
  static D dsub(D a, D b) { return _mm512_sub_pd(a, b); }
  // (lo, hi) / cnt rounded to float, stored to lanes [0, n).
  static void store_div(float* p, D lo, D hi, double cnt, int n) {
    const D c = _mm512_set1_pd(cnt);
    const __m256 a = _mm512_cvtpd_ps(_mm512_div_pd(lo, c)), b = _mm512_cvtpd_ps(_mm512_div_pd(hi, c));
    const R v = _mm512_insertf32x8(_mm512_castps256_ps512(a), b, 1);
    if (n == W)
      _mm512_storeu_ps(p, v);
    else
      _mm512_mask_storeu_ps(p, mask(n), v);
  }
};
#endif

#if defined(__AVX2__)
struct PoseAvx2 {
  using R = __m256;
  using D = __m256d;
  static constexpr int W = 8;
  static R load(const float* p) { return _mm256_load_ps(p); }
  static void store(float* p, R v) { _mm256_store_ps(p, v); }
  static R set1(float f) { return _mm256_set1_ps(f); }
  static R add(R a, R b) { return _mm256_add_ps(a, b); }
  static R sub(R a, R b) { return _mm256_sub_ps(a, b); }
  static R mul(R a, R b) { return _mm256_mul_ps(a, b); }
  static R div(R a, R b) { return _mm256_div_ps(a, b); }
  static R sqrt(R a) { return _mm256_sqrt_ps(a); }
  static R max(R a, R b) { return _mm256_max_ps(a, b); }
  static __m256i mask(int n) {
    return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  }
  static void load_d(const float* p, int n, D& lo, D& hi) {
    const R v = n == W ? _mm256_loadu_ps(p) : _mm256_maskload_ps(p, mask(n));  // masked-off lanes 0
    lo = _mm256_cvtps_pd(_mm256_castps256_ps128(v));
    hi = _mm256_cvtps_pd(_mm256_extractf128_ps(v, 1));
  }
  static D dzero() { return _mm256_setzero_pd(); }
  static D dadd(D a, D b) { return _mm256_add_pd(a, b); }
  static D dsub(D a, D b) { return _mm256_sub_pd(a, b); }
  static void store_div(float* p, D lo, D hi, double cnt, int n) {
    const D c = _mm256_set1_pd(cnt);
    const __m128 a = _mm256_cvtpd_ps(_mm256_div_pd(lo, c)), b = _mm256_cvtpd_ps(_mm256_div_pd(hi, c));
    const R v = _mm256_insertf128_ps(_mm256_castps128_ps256(a), b, 1);
    if (n == W)
      _mm256_storeu_ps(p, v);
    else
      _mm256_maskstore_ps(p, mask(n), v);
  }
};
#endif

#if defined(__aarch64__)
// 4 lanes; the double sums are two float64x2_t (lanes 0–1, 2–3). Tails through a stack
// buffer (NEON has no masked loads): only lanes [0, n) of p are read or written.
struct PoseNeon {
  using R = float32x4_t;
  using D = float64x2_t;
  static constexpr int W = 4;
  static R load(const float* p) { return vld1q_f32(p); }
  static void store(float* p, R v) { vst1q_f32(p, v); }
  static R set1(float f) { return vdupq_n_f32(f); }
  static R add(R a, R b) { return vaddq_f32(a, b); }
  static R sub(R a, R b) { return vsubq_f32(a, b); }
  static R mul(R a, R b) { return vmulq_f32(a, b); }
  static R div(R a, R b) { return vdivq_f32(a, b); }
  static R sqrt(R a) { return vsqrtq_f32(a); }
  static R max(R a, R b) { return vbslq_f32(vcgtq_f32(a, b), a, b); }  // maxps's rule (vec.h)
  static void load_d(const float* p, int n, D& lo, D& hi) {
    float t[W] = {0.f, 0.f, 0.f, 0.f};
    for (int i = 0; i < n; ++i) t[i] = p[i];
    const R v = vld1q_f32(t);
    lo = vcvt_f64_f32(vget_low_f32(v));
    hi = vcvt_high_f64_f32(v);
  }
  static D dzero() { return vdupq_n_f64(0.0); }
  static D dadd(D a, D b) { return vaddq_f64(a, b); }
  static D dsub(D a, D b) { return vsubq_f64(a, b); }
  static void store_div(float* p, D lo, D hi, double cnt, int n) {
    const D c = vdupq_n_f64(cnt);
    const R v = vcvt_high_f32_f64(vcvt_f32_f64(vdivq_f64(lo, c)), vdivq_f64(hi, c));
    float t[W];
    vst1q_f32(t, v);
    for (int i = 0; i < n; ++i) p[i] = t[i];
  }
};
#endif

#if defined(__wasm_simd128__)
// WebAssembly SIMD128, as PoseNeon: 4 lanes, the double sums in two f64x2 (lanes 0–1,
// 2–3), tails through a stack buffer. max is maxps's rule (vec.h).
struct PoseWasm {
  using R = v128_t;
  using D = v128_t;
  static constexpr int W = 4;
  static R load(const float* p) { return wasm_v128_load(p); }
  static void store(float* p, R v) { wasm_v128_store(p, v); }
  static R set1(float f) { return wasm_f32x4_splat(f); }
  static R add(R a, R b) { return wasm_f32x4_add(a, b); }
  static R sub(R a, R b) { return wasm_f32x4_sub(a, b); }
  static R mul(R a, R b) { return wasm_f32x4_mul(a, b); }
  static R div(R a, R b) { return wasm_f32x4_div(a, b); }
  static R sqrt(R a) { return wasm_f32x4_sqrt(a); }
  static R max(R a, R b) { return wasm_f32x4_pmax(b, a); }
  static void load_d(const float* p, int n, D& lo, D& hi) {
    alignas(16) float t[W] = {0.f, 0.f, 0.f, 0.f};
    for (int i = 0; i < n; ++i) t[i] = p[i];
    const R v = wasm_v128_load(t);
    lo = wasm_f64x2_promote_low_f32x4(v);
    hi = wasm_f64x2_promote_low_f32x4(wasm_i32x4_shuffle(v, v, 2, 3, 0, 1));
  }
  static D dzero() { return wasm_f64x2_splat(0.0); }
  static D dadd(D a, D b) { return wasm_f64x2_add(a, b); }
  static D dsub(D a, D b) { return wasm_f64x2_sub(a, b); }
  static void store_div(float* p, D lo, D hi, double cnt, int n) {
    const D c = wasm_f64x2_splat(cnt);
    const R v = wasm_i32x4_shuffle(wasm_f32x4_demote_f64x2_zero(wasm_f64x2_div(lo, c)),
                                   wasm_f32x4_demote_f64x2_zero(wasm_f64x2_div(hi, c)), 0, 1, 4, 5);
    alignas(16) float t[W];
    wasm_v128_store(t, v);
    for (int i = 0; i < n; ++i) p[i] = t[i];
  }
};
#endif

// One lane (hi unused): the portable path.
struct PoseScalar {
  using R = float;
  using D = double;
  static constexpr int W = 1;
  static R load(const float* p) { return *p; }
  static void store(float* p, R v) { *p = v; }
  static R set1(float f) { return f; }
  static R add(R a, R b) { return a + b; }
  static R sub(R a, R b) { return a - b; }
  static R mul(R a, R b) { return a * b; }
  static R div(R a, R b) { return a / b; }
  static R sqrt(R a) { return std::sqrt(a); }
  static R max(R a, R b) { return std::max(a, b); }
  static void load_d(const float* p, int, D& lo, D& hi) { lo = *p, hi = 0.0; }
  static D dzero() { return 0.0; }
  static D dadd(D a, D b) { return a + b; }
  static D dsub(D a, D b) { return a - b; }
  static void store_div(float* p, D lo, D, double cnt, int) { *p = static_cast<float>(lo / cnt); }
};

// max_ps(‖v‖, 1e-12) equals the reference's std::max for every non-NaN norm (a NaN
// input gives 1e-12 here, NaN there: NaN input rows are outside the contract).
template <class P>
void rot6d_to_rotmat_t(const float* r6, int n, float* Rm) {
  using R = typename P::R;
  constexpr int W = P::W;
  alignas(64) float in[6][W], out[9][W];
  const R eps = P::set1(1e-12f);
  for (int i0 = 0; i0 < n; i0 += W) {
    const int m = std::min(W, n - i0);
    const float* src = r6 + static_cast<int64_t>(i0) * 6;
    for (int l = 0; l < W; ++l)
      for (int k = 0; k < 6; ++k) in[k][l] = l < m ? src[l * 6 + k] : 0.f;
    const R r0 = P::load(in[0]), r1 = P::load(in[1]), r2 = P::load(in[2]);
    const R r3 = P::load(in[3]), r4 = P::load(in[4]), r5 = P::load(in[5]);
    const R n1 = P::max(P::sqrt(P::add(P::add(P::mul(r0, r0), P::mul(r1, r1)), P::mul(r2, r2))), eps);
    const R a0 = P::div(r0, n1), a1 = P::div(r1, n1), a2 = P::div(r2, n1);
    const R d = P::add(P::add(P::mul(a0, r3), P::mul(a1, r4)), P::mul(a2, r5));
    const R u0 = P::sub(r3, P::mul(d, a0)), u1 = P::sub(r4, P::mul(d, a1)), u2 = P::sub(r5, P::mul(d, a2));
    const R n2 = P::max(P::sqrt(P::add(P::add(P::mul(u0, u0), P::mul(u1, u1)), P::mul(u2, u2))), eps);
    const R c0 = P::div(u0, n2), c1 = P::div(u1, n2), c2 = P::div(u2, n2);
    P::store(out[0], a0), P::store(out[3], a1), P::store(out[6], a2);  // column b1
    P::store(out[1], c0), P::store(out[4], c1), P::store(out[7], c2);  // column b2
    P::store(out[2], P::sub(P::mul(a1, c2), P::mul(a2, c1)));          // column b3
    P::store(out[5], P::sub(P::mul(a2, c0), P::mul(a0, c2)));
    P::store(out[8], P::sub(P::mul(a0, c1), P::mul(a1, c0)));
    float* dst = Rm + static_cast<int64_t>(i0) * 9;
    for (int l = 0; l < m; ++l)
      for (int k = 0; k < 9; ++k) dst[l * 9 + k] = out[k][l];
  }
}

template <class P>
void smooth_t(const float* x, int T, int channels, int window, float* y) {
  using D = typename P::D;
  constexpr int W = P::W;
  const int half = window / 2;
  for (int c0 = 0; c0 < channels; c0 += W) {
    const int m = std::min(W, channels - c0);
    auto row = [&](int t) { return x + static_cast<int64_t>(t) * channels + c0; };
    D lo = P::dzero(), hi = P::dzero(), a, b;
    for (int s = 0; s <= std::min(half, T - 1); ++s) {  // window of frame 0
      P::load_d(row(s), m, a, b);
      lo = P::dadd(lo, a), hi = P::dadd(hi, b);
    }
    for (int t = 0; t < T; ++t) {
      const int first = std::max(0, t - half), last = std::min(T - 1, t + half);
      P::store_div(y + static_cast<int64_t>(t) * channels + c0, lo, hi, static_cast<double>(last - first + 1), m);
      if (t + half + 1 < T) {
        P::load_d(row(t + half + 1), m, a, b);
        lo = P::dadd(lo, a), hi = P::dadd(hi, b);
      }
      if (t - half >= 0) {
        P::load_d(row(t - half), m, a, b);
        lo = P::dsub(lo, a), hi = P::dsub(hi, b);
      }
    }
  }
}

}  // namespace imutext::pose
