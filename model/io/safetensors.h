#pragma once
// safetensors files: a memory-mapped, fully validated reader and a small writer.
// Format: 8-byte little-endian header length N, N bytes of JSON header, then the data
// section. Every check happens in open(), before any tensor is touched, so a bad file
// is rejected with a message naming the file and the tensor and never read out of
// bounds.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "imutext/error.h"

namespace imutext {

enum class DType { F32, F16, BF16, F64, I32, I64, U8 };

std::string_view dtype_name(DType t);
size_t dtype_size(DType t);

struct TensorInfo {
  std::string name;
  DType dtype;
  std::vector<int64_t> shape;
  size_t begin = 0;  // byte offsets inside the data section, [begin, end)
  size_t end = 0;
  int64_t numel() const;
};

// "[80, 6, 12]": shapes in error messages.
std::string shape_string(std::span<const int64_t> shape);

class SafeTensors {
 public:
  // Maps and validates `path`: header length against the file size, JSON syntax,
  // every entry's dtype, shape (non-negative, product without overflow),
  // data_offsets (inside the data section, size = numel * dtype size, no two tensors
  // overlapping, and the non-empty tensors tiling the data section with no hole and
  // nothing after the last), __metadata__ (string to string). Throws Error.
  static SafeTensors open(const std::string& path);
  // Same validation on bytes in memory (the fuzzer and corruption tests use it);
  // `label` stands in for the path in messages. The bytes are copied.
  static SafeTensors from_bytes(std::span<const std::byte> bytes, const std::string& label);

  SafeTensors(SafeTensors&&) noexcept;
  SafeTensors& operator=(SafeTensors&&) noexcept;
  ~SafeTensors();

  const std::string& path() const;
  bool has(std::string_view name) const;
  // Throws Error("<file>: no tensor '<name>'") when absent.
  const TensorInfo& info(std::string_view name) const;
  std::vector<std::string> names() const;  // sorted
  const std::map<std::string, std::string>& metadata() const;
  // Throws Error naming the file and key when absent.
  const std::string& metadata_value(std::string_view key) const;

  std::span<const std::byte> raw(std::string_view name) const;
  // The mapped file (empty for from_bytes): the address range Params views and the
  // fast engine must not point into.
  std::span<const std::byte> mapping() const;
  // Drops this process's resident pages of the whole mapping: madvise(MADV_DONTNEED).
  // The mapping is PROT_READ and MAP_PRIVATE, so it never holds a private
  // (copied-on-write) page: a later read maps the file's page again from the page cache
  // (a minor fault, a disk read if the cache evicted it) and sees the same bytes. Only
  // residency changes, never contents, so every view stays valid. A no-op for
  // from_bytes.
  void release_all() const;
  // Bytes [offset, offset + dst.size()) of `name` copied into dst. A mapped file is
  // read with pread, not through the mapping: copying out never makes a page of the
  // mapping resident. (Read through the mapping, one touch can map far more than its
  // page: packing 256 KB chunks, each released once packed, held up to 1.5 MB of the
  // file resident, 2 MB above the packed buffer at the peak.) Throws
  // Error naming the file and tensor for a range past the tensor or a failed read.
  void read(std::string_view name, size_t offset, std::span<std::byte> dst) const;
  // Converted copies (read as above). to_f32 accepts F32, F16 and BF16 (F16 with subnormals, Inf and
  // NaN as IEEE); to_i32 accepts I32 and I64 (range-checked). Wrong dtype throws.
  std::vector<float> to_f32(std::string_view name) const;
  // Elements [offset, offset + n) of `name` converted into dst (F32, F16, BF16).
  void to_f32(std::string_view name, size_t offset, size_t n, float* dst) const;
  std::vector<int32_t> to_i32(std::string_view name) const;
  // Checks the shape too: Error("<file>: tensor '<name>' has shape [..], expected [..]").
  std::vector<float> to_f32(std::string_view name, std::span<const int64_t> expected_shape) const;

 private:
  struct Impl;
  explicit SafeTensors(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Writes F32 / I32 tensors (outputs of `imutext run`, banks, test files). Tensors are
// written in name order, header padded with spaces to a multiple of 8.
class SafeTensorsWriter {
 public:
  SafeTensorsWriter() = default;
  SafeTensorsWriter(SafeTensorsWriter&&) noexcept = default;  // std::map: entries stay put
  SafeTensorsWriter& operator=(SafeTensorsWriter&&) noexcept = default;
  SafeTensorsWriter(const SafeTensorsWriter&) = delete;  // a copy's spans would point into this one
  SafeTensorsWriter& operator=(const SafeTensorsWriter&) = delete;
  void add_f32(const std::string& name, std::vector<int64_t> shape, std::span<const float> data);
  // The same without a copy: `data` must stay alive and unchanged until the last
  // bytes() / write() (a long sequence's outputs are not held twice).
  void add_f32_view(const std::string& name, std::vector<int64_t> shape, std::span<const float> data);
  void add_i32(const std::string& name, std::vector<int64_t> shape, std::span<const int32_t> data);
  void set_metadata(const std::string& key, const std::string& value);
  std::vector<std::byte> bytes() const;
  void write(const std::string& path) const;  // throws Error naming the path

 private:
  struct Entry {
    DType dtype;
    std::vector<int64_t> shape;
    std::vector<std::byte> owned;
    std::span<const std::byte> data;  // `owned`, or the caller's (add_f32_view)
  };
  void add(const std::string& name, DType dtype, std::vector<int64_t> shape, std::span<const std::byte> data,
           bool copy);
  std::string header() const;  // the JSON header, padded to a multiple of 8
  void pieces(const std::function<void(const void*, size_t)>& put) const;
  std::map<std::string, Entry> tensors_;
  std::map<std::string, std::string> metadata_;
};

// An F32 file written row by row (rows along the first dimension), for outputs larger
// than memory (`imutext run --mode stream` of any length): every shape is known up
// front, so the header goes first and the file is sized; put() places a row, buffered
// per tensor (rows in order are written in blocks); close() writes the rest and checks
// that every row came. The layout is SafeTensorsWriter's (names sorted, header padded
// to 8). The destructor closes the file without checking (an error path).
class SafeTensorsRowWriter {
 public:
  using Shapes = std::map<std::string, std::vector<int64_t>>;
  SafeTensorsRowWriter(const std::string& path, const Shapes& tensors,
                       const std::map<std::string, std::string>& metadata = {});
  ~SafeTensorsRowWriter();
  SafeTensorsRowWriter(const SafeTensorsRowWriter&) = delete;
  SafeTensorsRowWriter& operator=(const SafeTensorsRowWriter&) = delete;
  void put(const std::string& name, int64_t row, const float* data);
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace imutext
