#pragma once
// Binding a weights file to a configuration: the exact tensor list of SPEC §9 for a
// config, checked against the file (missing, unexpected, wrong shape), converted to
// F32 once at load.
#include <cstdint>
#include <map>
#include <memory>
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
  // Every tensor is copied (converted to F32): `file` may go.
  static Params bind(const SafeTensors& file, const Config& cfg);
  // The same on a mapped file the Params keeps: F32 tensors at a 4-byte aligned offset
  // are views into the mapping (no copy; little-endian hosts); F16 and BF16 tensors are
  // converted into heap copies, which stay for the plain engine.
  static Params bind(std::shared_ptr<const SafeTensors> file, const Config& cfg);

  Params() = default;
  Params(Params&&) noexcept = default;
  Params& operator=(Params&&) noexcept = default;
  Params(const Params&) = delete;  // the views point into this object's copies
  Params& operator=(const Params&) = delete;

  // Throws Error("no parameter '<name>'") for names not bound.
  std::span<const float> get(std::string_view name) const;
  const float* ptr(std::string_view name) const { return get(name).data(); }
  bool has(std::string_view name) const;
  bool has_clip() const { return has_clip_; }
  size_t count() const;  // number of scalar parameters

  // The mapped file the views point into (empty when every tensor is a copy).
  std::span<const std::byte> source() const;
  // Drops the resident pages of the file under part of a tensor, or under every tensor
  // (SafeTensors::release): the fast engine calls these once it has packed what it
  // runs from. Views stay valid (a read faults the page back in from the page cache),
  // so the plain engine still runs; copies are not touched.
  void release(std::span<const float> part) const;  // of get(name): the pages inside it
  void release_all() const;

 private:
  struct Tensor {
    std::vector<float> owned;     // F16/BF16 converted, or an F32 copy
    std::span<const float> view;  // into `owned` or into the mapping
  };
  static Params bind_impl(const SafeTensors& file, const Config& cfg, bool view);
  std::map<std::string, Tensor, std::less<>> tensors_;
  std::shared_ptr<const SafeTensors> file_;  // kept alive for the views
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

  // F32 tensors stay in the mapped file (Params views), their pages released after
  // the load's checks; the fast engine packs from them and releases them again.
  static Model load(const std::string& path);
  // The same on an opened file (SafeTensors::from_bytes in the fuzzer); path = file.path().
  // Every tensor is copied.
  static Model from_file(const SafeTensors& file);
};

}  // namespace imutext
