#pragma once
// Binding a weights file to a configuration: the exact tensor list of SPEC §9 for a
// config, checked against the file (missing, unexpected, wrong shape), converted to
// F32 once at load.
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "model/io/config.h"
#include "model/io/safetensors.h"

namespace imutext {

struct ParamSpec {
  std::string name;
  std::vector<int64_t> shape;
};

// Every tensor SPEC §9 names for `cfg`, in a fixed order (sensor, htt, text, fusion,
// head). `with_clip` includes the text.clip.* tensors (offline models only).
std::vector<ParamSpec> expected_params(const Config& cfg, bool with_clip);

class Params {
 public:
  // Throws Error naming the file and tensor: missing tensor, unexpected tensor,
  // shape mismatch, dtype not F32/F16/BF16, text.clip.* only partly present.
  static Params bind(const SafeTensors& file, const Config& cfg);

  // Throws Error("no parameter '<name>'") for names not bound.
  std::span<const float> get(std::string_view name) const;
  const float* ptr(std::string_view name) const { return get(name).data(); }
  bool has(std::string_view name) const;
  bool has_clip() const { return has_clip_; }
  size_t count() const;  // number of scalar parameters

 private:
  std::map<std::string, std::vector<float>, std::less<>> tensors_;
  bool has_clip_ = false;
};

// A loaded weights file: checks "imutext.format" == "1", parses "imutext.config",
// binds the parameters, and keeps the SHA-256 digest of the raw text.clip.* bytes
// (name order) for bank checks (SPEC §5). Read-only after load: sessions share it.
struct Model {
  std::string path;
  Config config;
  Params params;
  std::string clip_digest;  // hex, empty when the file has no text.clip.*

  static Model load(const std::string& path);
  // The same on an opened file (SafeTensors::from_bytes in the fuzzer); path = file.path().
  static Model from_file(const SafeTensors& file);
};

}  // namespace imutext
