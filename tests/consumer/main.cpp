// Streams a synthetic sequence with the public C++ API of an installed imutext
// (include/imutext/imutext.hpp, the only C++ header installed).
#include <cmath>
#include <cstdio>
#include <vector>

#include "imutext/imutext.hpp"

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  try {
    const imutext::api::Model model = imutext::api::Model::load(argv[1]);
    int64_t out = 0;
    imutext::api::Stream s(model,
                           {.threads = 1, .on_pose = [&](const imutext::api::Pose& p) { out += p.frame == out; }});
    std::vector<float> f(72, 0.f);
    for (int i = 0; i < 123; ++i) {
      for (int k = 0; k < 6; ++k) {
        const float a = 0.01f * i + k;
        const float R[9] = {std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1};
        for (int j = 0; j < 9; ++j) f[k * 12 + 3 + j] = R[j];
        f[k * 12] = 0.1f * k;
      }
      s.push(f.data());
    }
    s.finish();
    // A whole window through the same installed API.
    imutext::api::Session session(model, 1);
    std::vector<float> window(static_cast<size_t>(model.frames()) * 72, 0.f);
    for (int t = 0; t < model.frames(); ++t)
      for (int k = 0; k < 6; ++k)
        window[t * 72 + k * 12 + 3] = window[t * 72 + k * 12 + 7] = window[t * 72 + k * 12 + 11] = 1.f;
    const auto o = session.run(window.data());
    const bool finite = std::isfinite(o.rotmat[0]) && std::isfinite(o.head_out[0]);
    std::printf("consumer_cxx: %lld of 123 frames in order, window %s (%s)\n", static_cast<long long>(out),
                finite ? "finite" : "NOT finite", model.isa().c_str());
    return out == 123 && finite ? 0 : 1;
  } catch (const imutext::Error& e) {
    std::fprintf(stderr, "consumer_cxx: %s\n", e.what());
    return 1;
  }
}
