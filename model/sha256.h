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
  Sha256();
  void update(std::span<const std::byte> data);
  std::string hex_digest();  // finalises; lower-case hex, 64 characters

 private:
  void block(const uint8_t* p);
  std::array<uint32_t, 8> h_;
  std::array<uint8_t, 64> buf_{};
  size_t buf_len_ = 0;
  uint64_t total_ = 0;
};

}  // namespace imutext
