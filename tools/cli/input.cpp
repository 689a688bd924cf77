// The sequence input of `run` (and `eval`): a CSV recording or a safetensors file,
// calibrated and normalised (cli_common.h, read_imu_input).
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "model/api/error.h"
#include "model/drivers/preprocess.h"
#include "model/drivers/stream.h"
#include "model/io/quote.h"
#include "model/io/recording.h"
#include "tools/cli/cli_common.h"

namespace imutext::cli {

CalibrationOptions calibration_options(const Args& a) {
  CalibrationOptions o;
  if (a.has("acc-unit")) {
    const std::string& v = a.opt.at("acc-unit");
    if (v != "g" && v != "m/s2") throw Error("--acc-unit must be g or m/s2, got " + quote(v));
    o.unit = v == "g" ? AccelUnit::G : AccelUnit::MetersPerSecond2;
  }
  if (a.has("acc-frame")) {
    const std::string& v = a.opt.at("acc-frame");
    if (v != "global" && v != "sensor") throw Error("--acc-frame must be global or sensor, got " + quote(v));
    o.frame = v == "sensor" ? AccelFrame::Device : AccelFrame::World;
  }
  return o;
}

namespace {

// A safetensors file starts with its 8-byte header length and then '{' (SPEC §9); a CSV
// recording is text. A file that cannot be read is left to SafeTensors::open to name.
bool looks_like_safetensors(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return true;
  char head[9] = {};
  return f.read(head, sizeof head) && head[8] == '{';
}

}  // namespace

ImuInput read_imu_input(const Args& a, const Config& cfg, const std::string& path) {
  ImuInput in;
  in.source = display_path(path);  // for messages
  const std::string& src = in.source;
  const bool calibrate = a.has("calibrate-tpose") || a.has("acc-unit") || a.has("acc-frame");
  std::vector<float> raw;
  const bool csv = !looks_like_safetensors(path);
  if (csv) {
    Recording r = read_recording_csv(path);
    in.frames = r.frames;
    raw = std::move(r.raw);
  } else {
    in.file.emplace(SafeTensors::open(path));
    const SafeTensors& f = *in.file;
    const bool is_raw = !f.has("imu") && f.has("imu_raw");
    const std::string name = is_raw ? "imu_raw" : "imu";
    if (!f.has(name)) throw Error(src + ": needs a tensor 'imu' or 'imu_raw' [L,6,12] (or give a .csv recording)");
    const auto& info = f.info(name);
    if (info.shape.size() != 3 || info.shape[0] < 1 || info.shape[1] != 6 || info.shape[2] != 12)
      throw Error(src + ": tensor '" + name + "' has shape " + shape_string(info.shape) +
                  ", expected [L, 6, 12] with L >= 1");
    in.frames = info.shape[0];
    std::vector<float> x = f.to_f32(name);
    if (!is_raw && calibrate)
      throw Error(src + ": --calibrate-tpose, --acc-unit and --acc-frame are for raw readings (imu_raw or a .csv)");
    // Finite values and orthonormal rotations (model/drivers/stream.h), naming frame and sensor.
    for (int64_t t = 0; t < in.frames; ++t)
      check_frame(x.data() + t * cfg.imu_floats(), t, (src + ": " + name).c_str());
    if (!is_raw && f.has("imu_raw")) check_imu_matches_raw(f, cfg, x, src);
    if (!is_raw) {
      in.imu = std::move(x);
      return in;
    }
    raw = std::move(x);
  }
  if (csv || calibrate) {
    int64_t tpose = 0;
    if (a.has("calibrate-tpose")) {
      const std::string& v = a.opt.at("calibrate-tpose");
      char* end = nullptr;
      const double sec = std::strtod(v.c_str(), &end);
      if (v.empty() || *end || !(sec > 0) || sec > 1e6)
        throw Error("--calibrate-tpose must be a number of seconds > 0, got " + quote(v));
      tpose = static_cast<int64_t>(std::floor(sec * 60 + 0.5));
      in.tpose = tpose;
      if (tpose < 1 || tpose > in.frames)
        throw Error("--calibrate-tpose " + v + ": " + std::to_string(tpose) + " T-pose frames, " + src + " has " +
                    std::to_string(in.frames));
    }
    raw = calibrate_recording(raw.data(), in.frames, calibration_options(a), tpose);
  }
  in.imu.resize(raw.size());
  normalize_imu(raw.data(), in.frames, cfg.acc_scale, in.imu.data());
  return in;
}

}  // namespace imutext::cli
