#pragma once
// Binding a weights file to a configuration: the exact tensor list of SPEC §9 for a
// config, checked against the file (missing, unexpected, wrong shape, non-finite),
// read as F32 in place or converted (Params::bind).
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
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
  // converted to F32 the first time get() asks for one (the plain engine), on the heap,
  // and kept; read() copies a range out without keeping it (what the fast engine packs).
  static Params bind(std::shared_ptr<const SafeTensors> file, const Config& cfg);

  Params() = default;
  Params(Params&&) noexcept = default;
  Params& operator=(Params&&) noexcept = default;
  Params(const Params&) = delete;  // the views point into this object's copies
  Params& operator=(const Params&) = delete;

  // Throws Error("no parameter '<name>'") for names not bound. Thread-safe (a 16-bit
  // tensor is converted once).
  std::span<const float> get(std::string_view name) const;
  size_t size(std::string_view name) const;  // elements
  // Elements [offset, offset + n) of `name` as F32: a span into a copy, or, for a
  // tensor of a mapped file, read from the file into `scratch` (SafeTensors::read:
  // no page of the mapping becomes resident).
  std::span<const float> read(std::string_view name, size_t offset, size_t n, std::vector<float>& scratch) const;
  size_t converted_bytes() const;  // heap F32 copies made so far (16-bit tensors, unaligned F32)
  const float* ptr(std::string_view name) const { return get(name).data(); }
  bool has(std::string_view name) const;
  bool has_clip() const { return has_clip_; }
  size_t count() const;  // number of scalar parameters

  // The mapped file the views point into (empty when every tensor is a copy).
  std::span<const std::byte> source() const;
  // Drops the resident pages of the file (SafeTensors::release_all): the fast engine
  // calls it once it has built what it runs from. Views stay valid (a read faults the
  // page back in from the page cache), so the plain engine still runs; copies are not
  // touched.
  void release_all() const;

 private:
  struct Tensor {
    std::span<const std::byte> raw;  // the file's bytes (mapped files only)
    size_t n = 0, elem = 4;          // elements, bytes per element in the file
    bool lazy = false;               // 16-bit, converted at the first get()
    mutable std::once_flag once;
    mutable std::vector<float> owned;     // F16/BF16 converted, or an F32 copy
    mutable std::span<const float> view;  // into `owned` or into the mapping
  };
  const Tensor& find(std::string_view name) const;
  static Params bind_impl(const SafeTensors& file, const Config& cfg, bool view);
  std::map<std::string, Tensor, std::less<>> tensors_;
  std::shared_ptr<const SafeTensors> file_;  // kept alive for the views
  bool has_clip_ = false;
};

// A loaded weights file: checks "imutext.format" == "1", parses "imutext.config",
// binds the parameters, and keeps the SHA-256 digest of the raw text.clip.* bytes
// (name order) for bank checks (SPEC §5). Read-only after load: sessions share it.
// SHA-256 (hex) of every tensor's stored bytes, in name order: a golden records the one
// of its weights (export.py's imutext.weights_digest), so another model's is named.
std::string weights_digest(const SafeTensors& file);

struct Model {
  std::string path;
  Config config;
  Params params;
  std::string clip_digest;  // hex, empty when the file has no text.clip.*

  // Tensors stay in the mapped file (Params views; 16-bit ones converted on demand),
  // their pages released after the load's checks; the fast engine packs from them and
  // releases them again.
  static Model load(const std::string& path);
  // The same on an opened file (SafeTensors::from_bytes in the fuzzer); path = file.path().
  // Every tensor is copied.
  static Model from_file(const SafeTensors& file);
};

}  // namespace imutext
