#pragma once
// Head post-processing (SPEC §7): 6D rotation → matrix, and the offline moving average.
//
//   rot6d_to_rotmat_ref, smooth_ref   the scalar oracles
//   pose_variants()                   every variant (avx512, avx2, neon, scalar), for tests and
//                                     benchmarks
//   pose_variant(isa)                 the one a compiled model runs for `isa`
#include <span>
#include <string_view>

#include "kernels/common/cpu.h"

namespace imutext {

// r: 6 floats, R: 3×3 row-major with columns b1 b2 b3 (Gram–Schmidt, normalize divides
// by max(‖v‖, 1e-12) as F.normalize).
void rot6d_to_rotmat_ref(const float* r, float* R);

// Centred moving average over time of `channels` channels: frame t averages the frames
// that exist in [t − window/2, t + window/2] (fewer at the ends). x, y: [T, channels],
// must not alias.
void smooth_ref(const float* x, int T, int channels, int window, float* y);

// Variants. rot6d: n 6D vectors r6 [n, 6] → n matrices R [n, 3, 3], each as
// rot6d_to_rotmat_ref, with the same operations in the same order (IEEE sqrt and
// division, no FMA): a few ulp from the reference (whose mul+add the compiler contracts
// to FMAs), times the conditioning ‖r[3:6]‖/‖u‖ in b2 and b3; zero vectors give zeros
// as there. Vectorised across the n vectors (a stack transpose of W = 16 / 8 / 4 / 1 at a
// time, the "stack16" of the name). No allocation.
// smooth: same contract as smooth_ref: a running sum over time in double, vectorised
// across channels, each output rounded once to float (within 1 ulp of the reference
// plus the running sum's T·2^-53·max|x|). x, y must not alias. No allocation.
using Rot6dFn = void (*)(const float* r6, int n, float* R);
using SmoothFn = void (*)(const float* x, int T, int channels, int window, float* y);
struct PoseVariant {
  std::string_view name;  // "f32-pose-stack16-avx512"
  Isa isa;
  Rot6dFn rot6d;
  SmoothFn smooth;
  bool supported() const { return isa_supported(isa); }
};
std::span<const PoseVariant> pose_variants();
// The variant of `isa` a compiled model runs (kernels/common/registry.h).
const PoseVariant& pose_variant(Isa isa);

namespace detail {
std::span<const PoseVariant> pose_variants_avx512();  // pose_avx512.cpp
std::span<const PoseVariant> pose_variants_avx2();    // pose_avx2.cpp
std::span<const PoseVariant> pose_variants_neon();    // pose_neon.cpp (AArch64)
std::span<const PoseVariant> pose_variants_wasm();    // pose_wasm.cpp (Emscripten)
}  // namespace detail

}  // namespace imutext
