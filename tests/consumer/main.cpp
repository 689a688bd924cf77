// Streams a synthetic sequence with the C++ API of an installed imutext.
#include <cmath>
#include <cstdio>
#include <vector>

#include "model/drivers/stream.h"

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  try {
    const imutext::Model model = imutext::Model::load(argv[1]);
    int64_t out = 0;
    imutext::Stream s(imutext::CompiledModel::compile(model),
                      {.threads = 1, .on_pose = [&](const imutext::StreamPose& p) { out += p.frame == out; }});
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
    std::printf("consumer_cxx: %lld of 123 frames in order\n", static_cast<long long>(out));
    return out == 123 ? 0 : 1;
  } catch (const imutext::Error& e) {
    std::fprintf(stderr, "consumer_cxx: %s\n", e.what());
    return 1;
  }
}
