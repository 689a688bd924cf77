#pragma once
// SHA-256 (FIPS 180-4), incremental, for the label-bank CLIP digest (SPEC §5).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace imutext {

class Sha256 {
 public:
  // kBest uses the x86 SHA extensions when the CPU has them (the 152 MB CLIP digest of a
  // base offline model was most of its load time; rates in bench/RESULTS.md, "SHA-256"),
  // else the portable compression; kPortable always the latter (the tests' oracle).
  enum class Impl { kBest, kPortable };
  explicit Sha256(Impl impl = Impl::kBest);
  void update(std::span<const std::byte> data);
  std::string hex_digest();  // finalises; lower-case hex, 64 characters
  static bool sha_extensions_supported();

 private:
  void blocks(const uint8_t* p, size_t n);
  bool shani_;
  std::array<uint32_t, 8> h_;
  std::array<uint8_t, 64> buf_{};
  size_t buf_len_ = 0;
  uint64_t total_ = 0;
};

}  // namespace imutext
