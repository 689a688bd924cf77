#pragma once
// Preprocessing ops that sit outside the fixed-shape graph: SPEC §1 root-frame
// normalisation and the §5/§6 sinusoidal encodings.
#include <cstdint>
#include <vector>

namespace imutext {

// raw, out: [frames, 6, 12] (acceleration 3, then row-major R 9, per sensor).
// R'_root = R_root, R'_s = R_rootᵀ R_s; a'_root = R_rootᵀ a_root / acc_scale,
// a'_s = R_rootᵀ (a_s − a_root) / acc_scale. raw and out must not alias.
void normalize_imu(const float* raw, int64_t frames, float acc_scale, float* out);

// sinusoid_d(t)[2k] = sin(t / 10000^(2k/d)), [2k+1] = cos(...), in double, rounded to
// float. d must be even. Adds into out[0..d) when `accumulate`, else writes.
// `divisors`, when given, are sinusoid_divisors(d): the same values, so the same bits,
// without a pow per pair (pow was most of a sinusoid's time: bench/RESULTS.md, "Label
// rows without pow").
void sinusoid(double t, int d, float* out, bool accumulate, const double* divisors = nullptr);
// 10000^(2k/d) for k < d/2.
std::vector<double> sinusoid_divisors(int d);

}  // namespace imutext
