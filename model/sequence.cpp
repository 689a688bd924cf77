#include "model/sequence.h"

#include <algorithm>
#include <chrono>
#include <string>


namespace imutext {

SequenceOutputs run_stream(const Config& cfg, const float* imu, int64_t L,
                           const WindowRunner& run) {
  if (L < 1) throw Error("stream: the sequence has no frames");
  const int T = cfg.frames, hop = cfg.stream_hop, emit0 = cfg.stream_emit, Y = cfg.head_out();
  SequenceOutputs out;
  out.frames = L;
  out.sigma.assign(static_cast<size_t>(L) * 72, 0.f);
  out.head_out.assign(static_cast<size_t>(L) * Y, 0.f);
  out.rotmat.assign(static_cast<size_t>(L) * 135, 0.f);

  std::vector<float> window(static_cast<size_t>(T) * 72);
  int64_t emitted = 0;  // frames [0, emitted) are done, in order
  for (int64_t n = hop; emitted < L; n += hop) {
    // Window [n−T, n): indices below 0 repeat frame 0, past L−1 repeat the last frame.
    for (int i = 0; i < T; ++i) {
      const int64_t f = std::clamp<int64_t>(n - T + i, 0, L - 1);
      std::copy_n(imu + f * 72, 72, window.data() + static_cast<size_t>(i) * 72);
    }
    const int64_t first = n - T + emit0;
    if (first + hop <= 0) continue;  // nothing real to emit yet: no run needed
    const auto t0 = std::chrono::steady_clock::now();
    const WindowOutputs w = run(window.data());
    out.window_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    ++out.windows;
    for (int k = 0; k < hop; ++k) {
      const int64_t f = first + k;
      if (f < 0 || f >= L) continue;
      if (f != emitted) throw Error("stream: internal error, frame " + std::to_string(f) +
                                    " emitted out of order");
      const int pos = emit0 + k;
      std::copy_n(w.sigma.data() + static_cast<size_t>(pos) * 72, 72, out.sigma.data() + f * 72);
      std::copy_n(w.head_out.data() + static_cast<size_t>(pos) * Y, Y, out.head_out.data() + f * Y);
      std::copy_n(w.rotmat.data() + static_cast<size_t>(pos) * 135, 135, out.rotmat.data() + f * 135);
      ++emitted;
    }
  }
  return out;
}

}  // namespace imutext
