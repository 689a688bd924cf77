#include "model/io/frame.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "imutext/error.h"
#include "model/io/config.h"

namespace imutext {

namespace {
const char* const kSensorNames[6] = {"root/pelvis", "left lower leg", "right lower leg",
                                     "left wrist",  "right wrist",    "head"};
}  // namespace

bool rotation_ok(const float* R, double& worst, double& det) {
  worst = 0;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      double d = 0;  // (RᵀR)[a][b] = Σ_k R[k][a] R[k][b]
      for (int k = 0; k < 3; ++k) d += static_cast<double>(R[k * 3 + a]) * R[k * 3 + b];
      worst = std::max(worst, std::abs(d - (a == b ? 1.0 : 0.0)));
    }
  det = static_cast<double>(R[0]) * (R[4] * R[8] - R[5] * R[7]) -
        static_cast<double>(R[1]) * (R[3] * R[8] - R[5] * R[6]) +
        static_cast<double>(R[2]) * (R[3] * R[7] - R[4] * R[6]);
  return std::isfinite(worst) && worst <= kRotationTolerance && det > 0;
}

void check_frame(const float* frame, int64_t frame_index, const char* what) {
  for (int s = 0; s < Config::kSensors; ++s) {
    const float* x = frame + s * Config::kSensorChannels;
    const auto where = [&] {
      return std::string(what) + " frame " + std::to_string(frame_index) + ", sensor " + std::to_string(s) + " (" +
             kSensorNames[s] + ")";
    };
    for (int j = 0; j < Config::kSensorChannels; ++j)
      if (!std::isfinite(x[j]))
        throw Error(where() + ": " + (j < 3 ? "acceleration" : "rotation") + " value " + std::to_string(j) +
                    " is not finite");
    double worst = 0, det = 0;
    if (!rotation_ok(x + 3, worst, det)) {
      char buf[160];
      std::snprintf(buf, sizeof buf,
                    ": rotation is not orthonormal (max|R^T R - I| = %.3g, det = %.3g; need <= %.0e and > 0)", worst,
                    det, static_cast<double>(kRotationTolerance));
      throw Error(where() + buf);
    }
  }
}

}  // namespace imutext
