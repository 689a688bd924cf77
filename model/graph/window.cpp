#include "model/graph/window.h"

#include <cmath>
#include <string>

#include "imutext/error.h"

namespace imutext {
namespace {

void check_labels(const Config& cfg, const WindowLabels& lb) {
  const TextConfig& tc = *cfg.text;
  if (lb.n < 0 || lb.n > cfg.max_labels)
    throw Error("labels: " + std::to_string(lb.n) + " labels, at most max_labels = " + std::to_string(cfg.max_labels) +
                " allowed");
  if (lb.group.size() != static_cast<size_t>(lb.n) || lb.time.size() != static_cast<size_t>(lb.n))
    throw Error("labels: label_group and label_time must have one entry per label (" + std::to_string(lb.n) + ")");
  if (lb.clip.empty() && lb.tokens.size() != static_cast<size_t>(lb.n) * tc.context)
    throw Error("labels: label_tokens must be [" + std::to_string(lb.n) + ", " + std::to_string(tc.context) + "]");
  if (!lb.clip.empty() && lb.clip.size() != static_cast<size_t>(lb.n) * tc.width)
    throw Error("labels: CLIP features must be [" + std::to_string(lb.n) + ", " + std::to_string(tc.width) + "]");
  for (int i = 0; i < lb.n; ++i) {
    if (lb.group[i] != 0 && lb.group[i] != 1)
      throw Error("labels: label " + std::to_string(i) + " has group " + std::to_string(lb.group[i]) +
                  ", expected 0 (sequence) or 1 (frame)");
    if (!std::isfinite(lb.time[i])) throw Error("labels: label " + std::to_string(i) + " has a non-finite time");
  }
}

}  // namespace

void check_window_finite(const float* imu, int frames, const std::string& source) {
  static const char* const kSensorNames[6] = {"root/pelvis", "left lower leg", "right lower leg",
                                              "left wrist",  "right wrist",    "head"};
  constexpr int F = Config::imu_floats(), K = Config::kSensorChannels;
  const size_t n = static_cast<size_t>(frames) * F;
  bool bad = false;
  for (size_t i = 0; i < n; ++i) bad |= !(std::fabs(imu[i]) <= 3.4028235e38f);  // NaN fails too
  if (!bad) return;
  for (size_t i = 0; i < n; ++i) {
    if (std::isfinite(imu[i])) continue;
    const int t = static_cast<int>(i / F), s = static_cast<int>(i % F / K), j = static_cast<int>(i % K);
    throw Error(source + ": window frame " + std::to_string(t) + ", sensor " + std::to_string(s) + " (" +
                kSensorNames[s] + "): " + (j < 3 ? "acceleration" : "rotation") + " value " + std::to_string(j) +
                " is " + (std::isnan(imu[i]) ? "NaN" : "infinite"));
  }
}

void check_window_inputs(const Config& cfg, const float* imu, const WindowLabels* labels, const std::string& source) {
  check_window_finite(imu, cfg.frames, source);
  if (cfg.offline() && !labels) throw Error(source + ": an offline model needs labels");
  if (!cfg.offline() && labels) throw Error(source + ": an online model takes no labels");
  if (labels) check_labels(cfg, *labels);
}

namespace {
void check_finite(const std::vector<float>& v, int per_frame, const char* name, const std::string& source, int first,
                  int count) {
  const size_t b = static_cast<size_t>(first) * per_frame,
               e = count < 0 ? v.size() : static_cast<size_t>(first + count) * per_frame;
  bool bad = false;
  for (size_t i = b; i < e; ++i) bad |= !(std::fabs(v[i]) <= 3.4028235e38f);  // NaN fails too
  if (!bad) return;
  for (size_t i = b; i < e; ++i) {
    if (std::isfinite(v[i])) continue;
    throw Error(source + ": output '" + name + "' frame " + std::to_string(i / per_frame) + " value " +
                std::to_string(i % per_frame) + " is " + (std::isnan(v[i]) ? "NaN" : "infinite") +
                " (the weights or the input overflow float)");
  }
}
}  // namespace

void check_window_outputs(const Config& cfg, const WindowOutputs& out, const std::string& source, int first,
                          int count) {
  check_finite(out.sigma, cfg.sigma_floats(), "sigma", source, first, count);
  check_finite(out.head_out, cfg.head_out(), "head_out", source, first, count);
  check_finite(out.rotmat, cfg.rotmat_floats(), "rotmat", source, first, count);
  if (out.has_sim && !std::isfinite(out.sim)) throw Error(source + ": output 'sim' is not finite");
}

}  // namespace imutext
