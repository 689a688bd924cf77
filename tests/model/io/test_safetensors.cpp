// safetensors reader/writer: round trips, half-precision decoding, every rejection
// path of open()/from_bytes() with its message, and a corruption sweep.
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "model/io/safetensors.h"
#include "tests/support/test_util.h"

namespace imutext {
namespace {

using Bytes = std::vector<std::byte>;

// A file by hand: 8-byte little-endian length, the header text, then `data`.
Bytes assemble(const std::string& header, const Bytes& data = {}, uint64_t length_field = ~0ull) {
  const uint64_t n = length_field == ~0ull ? header.size() : length_field;
  Bytes out(8);
  std::memcpy(out.data(), &n, 8);
  for (char ch : header) out.push_back(static_cast<std::byte>(ch));
  out.insert(out.end(), data.begin(), data.end());
  return out;
}

Bytes zeros(size_t n) { return Bytes(n, std::byte{0}); }

template <class T>
Bytes raw_of(const std::vector<T>& v) {
  auto s = std::as_bytes(std::span<const T>(v));
  return {s.begin(), s.end()};
}

SafeTensors parse(const Bytes& b) { return SafeTensors::from_bytes(b, "mem.safetensors"); }

uint32_t bits(float f) { return std::bit_cast<uint32_t>(f); }

// --- round trips -------------------------------------------------------------------

SafeTensorsWriter sample_writer() {
  SafeTensorsWriter w;
  w.add_f32("weights.b", {2, 3}, std::vector<float>{1.5f, -2.f, 3.25f, 0.f, -0.f, 1e-30f});
  w.add_i32("labels", {4}, std::vector<int32_t>{7, -1, 2147483647, -2147483647 - 1});
  w.add_f32("empty", {0, 3}, std::vector<float>{});
  w.add_f32("scalar", {}, std::vector<float>{42.f});
  w.set_metadata("imutext.format", "1");
  w.set_metadata("note", "héllo \"quoted\"");
  return w;
}

void check_sample(const SafeTensors& f) {
  EXPECT_EQ(f.names(), (std::vector<std::string>{"empty", "labels", "scalar", "weights.b"}));
  const TensorInfo& b = f.info("weights.b");
  EXPECT_EQ(b.dtype, DType::F32);
  EXPECT_EQ(b.shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(b.numel(), 6);
  EXPECT_EQ(b.end - b.begin, 24u);
  const std::vector<float> v = f.to_f32("weights.b");
  const std::vector<float> want{1.5f, -2.f, 3.25f, 0.f, -0.f, 1e-30f};
  ASSERT_EQ(v.size(), want.size());
  for (size_t i = 0; i < v.size(); ++i) EXPECT_EQ(bits(v[i]), bits(want[i])) << i;
  EXPECT_EQ(f.to_i32("labels"), (std::vector<int32_t>{7, -1, 2147483647, -2147483647 - 1}));
  EXPECT_EQ(f.info("labels").dtype, DType::I32);
  EXPECT_TRUE(f.to_f32("empty").empty());
  EXPECT_EQ(f.info("empty").shape, (std::vector<int64_t>{0, 3}));
  EXPECT_EQ(f.to_f32("scalar"), std::vector<float>{42.f});
  EXPECT_TRUE(f.info("scalar").shape.empty());
  EXPECT_EQ(f.raw("weights.b").size(), 24u);
  EXPECT_EQ(f.metadata().size(), 2u);
  EXPECT_EQ(f.metadata_value("imutext.format"), "1");
  EXPECT_EQ(f.metadata_value("note"), "héllo \"quoted\"");
  EXPECT_TRUE(f.has("labels"));
  EXPECT_FALSE(f.has("label"));
}

TEST(SafeTensors, WriterReaderRoundTripInMemory) {
  const Bytes b = sample_writer().bytes();
  uint64_t n;
  std::memcpy(&n, b.data(), 8);
  EXPECT_EQ(n % 8, 0u) << "header padded to a multiple of 8";
  const std::string header(reinterpret_cast<const char*>(b.data()) + 8, n);
  // Data in name order: "empty" (0 bytes), "labels", "scalar", "weights.b".
  EXPECT_NE(header.find(R"("labels":{"data_offsets":[0,16])"), std::string::npos) << header;
  EXPECT_NE(header.find(R"("scalar":{"data_offsets":[16,20])"), std::string::npos) << header;
  EXPECT_NE(header.find(R"("weights.b":{"data_offsets":[20,44])"), std::string::npos) << header;
  const size_t json_end = header.rfind('}') + 1;
  EXPECT_GT(json_end, 0u);
  EXPECT_EQ(header.find_first_not_of(' ', json_end), std::string::npos) << "padding is spaces";
  EXPECT_LT(header.size() - json_end, 8u);
  EXPECT_EQ(b.size(), 8 + n + 44);
  const SafeTensors f = parse(b);
  EXPECT_EQ(f.path(), "mem.safetensors");
  check_sample(f);
}

TEST(SafeTensors, WriteThenOpenMapped) {
  const std::string path = ::testing::TempDir() + "imutext_roundtrip.safetensors";
  sample_writer().write(path);
  {
    const SafeTensors f = SafeTensors::open(path);
    EXPECT_EQ(f.path(), path);
    check_sample(f);
    SafeTensors moved = SafeTensors::open(path);
    SafeTensors other = std::move(moved);
    check_sample(other);
  }
  // write() streams the tensors one by one: the file must be bytes(), byte for byte.
  {
    const std::vector<std::byte> want = sample_writer().bytes();
    std::ifstream in(path, std::ios::binary);
    const std::string got((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_EQ(got.size(), want.size());
    EXPECT_EQ(std::memcmp(got.data(), want.data(), want.size()), 0);
  }
  std::filesystem::remove(path);
  EXPECT_ERROR(sample_writer().write("/nonexistent-dir/x.safetensors"), "/nonexistent-dir/x.safetensors",
               "cannot write");
}

// add_f32_view writes the caller's floats where they are: the same file as add_f32,
// and a change made before write() shows in the file (no copy was taken).
TEST(SafeTensors, AddF32ViewWritesTheCallersFloats) {
  std::vector<float> v{1.5f, -2.f, 3.25f, 0.f, -0.f, 1e-30f};
  SafeTensorsWriter copy, view;
  copy.add_f32("t", {2, 3}, v);
  view.add_f32_view("t", {2, 3}, v);
  EXPECT_EQ(copy.bytes(), view.bytes());
  v[4] = 7.f;
  EXPECT_EQ(parse(copy.bytes()).to_f32("t")[4], -0.f);
  EXPECT_EQ(parse(view.bytes()).to_f32("t")[4], 7.f);
  EXPECT_ERROR(view.add_f32_view("t", {6}, v), "'t'", "added twice");
  EXPECT_ERROR(view.add_f32_view("u", {4}, v), "'u'");
}

TEST(SafeTensors, OpenRejectsMissingEmptyAndTinyFiles) {
  const std::string dir = ::testing::TempDir();
  EXPECT_ERROR(SafeTensors::open(dir + "does-not-exist.safetensors"), "does-not-exist.safetensors", "cannot open");
  EXPECT_ERROR(SafeTensors::open(dir), "not a regular file");
  const std::string empty = dir + "imutext_empty.safetensors";
  { std::ofstream(empty, std::ios::binary); }
  EXPECT_ERROR(SafeTensors::open(empty), empty, "0 bytes", "too short");
  const std::string tiny = dir + "imutext_tiny.safetensors";
  { std::ofstream(tiny, std::ios::binary) << "abcde"; }
  EXPECT_ERROR(SafeTensors::open(tiny), tiny, "5 bytes", "too short");
  std::filesystem::remove(empty);
  std::filesystem::remove(tiny);
}

TEST(SafeTensors, WriterRejectsBadInput) {
  SafeTensorsWriter w;
  EXPECT_ERROR(w.add_f32("x", {2, 2}, std::vector<float>{1, 2, 3}), "'x'", "[2, 2]", "4 elements", "data has 3");
  EXPECT_ERROR(w.add_f32("x", {-1}, std::vector<float>{}), "'x'", "negative");
  EXPECT_ERROR(w.add_f32("__metadata__", {1}, std::vector<float>{1}), "bad tensor name");
  w.add_f32("x", {1}, std::vector<float>{1});
  EXPECT_ERROR(w.add_i32("x", {1}, std::vector<int32_t>{1}), "'x'", "added twice");
}

// --- conversions -------------------------------------------------------------------

Bytes u16_file(const char* dtype, const std::vector<uint16_t>& v) {
  const std::string n = std::to_string(v.size());
  return assemble(std::string(R"({"h":{"dtype":")") + dtype + R"(","shape":[)" + n + R"(],"data_offsets":[0,)" +
                      std::to_string(2 * v.size()) + "]}}",
                  raw_of(v));
}

// A mapped file's to_f32 / read copy with pread, not through the mapping: against the
// same bytes parsed in memory (memcpy), at offsets crossing the 16-bit block size; a
// range past the tensor and a file cut short after open name the tensor.
TEST(SafeTensors, MappedReadsEqualInMemoryReads) {
  std::vector<uint16_t> h(65536 + 37);
  for (size_t i = 0; i < h.size(); ++i) h[i] = static_cast<uint16_t>(i * 40503u);
  const std::string path = ::testing::TempDir() + "imutext_pread.safetensors";
  for (const char* dtype : {"F16", "BF16"}) {
    const Bytes b = u16_file(dtype, h);
    { std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), b.size()); }
    const SafeTensors mapped = SafeTensors::open(path), mem = parse(b);
    const auto want = mem.to_f32("h");
    const auto got = mapped.to_f32("h");
    ASSERT_EQ(got.size(), want.size());
    int bad = 0;
    for (size_t i = 0; i < got.size(); ++i) bad += std::memcmp(&got[i], &want[i], 4) != 0;
    EXPECT_EQ(bad, 0) << dtype;
    for (const size_t at : {size_t{1}, size_t{4095}, size_t{4096}, size_t{61000}}) {
      std::vector<float> part(4500);
      const size_t n = std::min(part.size(), h.size() - at);
      mapped.to_f32("h", at, n, part.data());
      EXPECT_EQ(std::memcmp(part.data(), want.data() + at, 4 * n), 0) << dtype << " at " << at;
    }
    Bytes raw(101);
    mapped.read("h", 3, raw);
    EXPECT_EQ(std::memcmp(raw.data(), mapped.raw("h").data() + 3, raw.size()), 0) << dtype;
    EXPECT_ERROR(mapped.read("h", 2 * h.size() - 100, raw), path, "'h'", "past its");
    std::filesystem::resize_file(path, b.size() / 2);
    std::vector<float> ten(10);
    EXPECT_ERROR(mapped.to_f32("h", h.size() - 10, 10, ten.data()), path, "'h'", "shorter than when it was opened");
  }
  std::filesystem::remove(path);
}

TEST(SafeTensors, F16DecodesExactly) {
  const std::vector<uint16_t> h{0x3C00, 0xC100, 0x7BFF, 0x0001, 0x03FF, 0x0400,
                                0x7C00, 0xFC00, 0x8000, 0x0000, 0x3555, 0x8001};
  const std::vector<float> want{1.f,
                                -2.5f,
                                65504.f,
                                std::ldexp(1.f, -24),
                                std::ldexp(1023.f, -24),
                                std::ldexp(1.f, -14),
                                std::numeric_limits<float>::infinity(),
                                -std::numeric_limits<float>::infinity(),
                                -0.f,
                                0.f,
                                0.333251953125f,
                                -std::ldexp(1.f, -24)};
  const SafeTensors f = parse(u16_file("F16", h));
  const std::vector<float> v = f.to_f32("h");
  ASSERT_EQ(v.size(), want.size());
  for (size_t i = 0; i < v.size(); ++i) {
    EXPECT_EQ(bits(v[i]), bits(want[i])) << "F16 0x" << std::hex << h[i] << " -> " << v[i];
  }
  EXPECT_TRUE(std::signbit(v[8]));
  const std::vector<float> nan = parse(u16_file("F16", {0x7E00, 0xFE00, 0x7C01})).to_f32("h");
  for (float x : nan) EXPECT_TRUE(std::isnan(x));
  EXPECT_TRUE(std::signbit(nan[1]));
}

// The compiler's IEEE half type: GCC 12 has _Float16 in C++ on x86-64 but not on
// AArch64, where the ACLE's __fp16 (IEEE format by default) is the same conversion.
#if defined(__aarch64__)
#define IMUTEXT_COMPILER_HALF __fp16
#elif defined(__FLT16_MAX__)
#define IMUTEXT_COMPILER_HALF _Float16
#endif
#if defined(IMUTEXT_COMPILER_HALF)
// Every one of the 65536 half-precision patterns agrees with the compiler's half type.
TEST(SafeTensors, F16AllPatternsMatchCompiler) {
  std::vector<uint16_t> all(65536);
  for (uint32_t i = 0; i < 65536; ++i) all[i] = static_cast<uint16_t>(i);
  const std::vector<float> v = parse(u16_file("F16", all)).to_f32("h");
  int bad = 0;
  for (uint32_t i = 0; i < 65536; ++i) {
    const float ref = static_cast<float>(std::bit_cast<IMUTEXT_COMPILER_HALF>(all[i]));
    if (std::isnan(ref) ? !std::isnan(v[i]) : bits(ref) != bits(v[i])) {
      if (++bad < 5) ADD_FAILURE() << "F16 0x" << std::hex << i << ": " << v[i] << " vs " << ref;
    }
  }
  EXPECT_EQ(bad, 0);
}
#endif

TEST(SafeTensors, BF16DecodesExactly) {
  const std::vector<uint16_t> h{0x3F80, 0xC020, 0x477F, 0x0001, 0x7F80, 0xFF80, 0x8000, 0x7F7F};
  const std::vector<float> want{1.f,
                                -2.5f,
                                65280.f,
                                std::ldexp(1.f, -133),
                                std::numeric_limits<float>::infinity(),
                                -std::numeric_limits<float>::infinity(),
                                -0.f,
                                std::ldexp(255.f, 120)};
  const std::vector<float> v = parse(u16_file("BF16", h)).to_f32("h");
  ASSERT_EQ(v.size(), want.size());
  for (size_t i = 0; i < v.size(); ++i) {
    EXPECT_EQ(bits(v[i]), bits(want[i])) << "BF16 0x" << std::hex << h[i] << " -> " << v[i];
  }
  EXPECT_TRUE(std::isnan(parse(u16_file("BF16", {0x7FC0})).to_f32("h")[0]));
}

TEST(SafeTensors, I64ToI32RangeChecked) {
  const std::vector<int64_t> ok{0, -5, 2147483647, -2147483648LL};
  const Bytes good = assemble(R"({"t":{"dtype":"I64","shape":[4],"data_offsets":[0,32]}})", raw_of(ok));
  EXPECT_EQ(parse(good).to_i32("t"), (std::vector<int32_t>{0, -5, 2147483647, -2147483647 - 1}));
  const std::vector<int64_t> big{1, 2147483648LL};
  const Bytes bad = assemble(R"({"t":{"dtype":"I64","shape":[2],"data_offsets":[0,16]}})", raw_of(big));
  EXPECT_ERROR(parse(bad).to_i32("t"), "mem.safetensors", "'t'", "element 1", "2147483648", "I32");
  const std::vector<int64_t> small{-2147483649LL};
  const Bytes bad2 = assemble(R"({"t":{"dtype":"I64","shape":[1],"data_offsets":[0,8]}})", raw_of(small));
  EXPECT_ERROR(parse(bad2).to_i32("t"), "'t'", "element 0", "-2147483649");
}

TEST(SafeTensors, WrongDtypeAndShapeAndName) {
  const SafeTensors f = parse(sample_writer().bytes());
  EXPECT_ERROR(f.to_f32("labels"), "mem.safetensors", "'labels'", "I32", "expected F32, F16 or BF16");
  EXPECT_ERROR(f.to_i32("weights.b"), "mem.safetensors", "'weights.b'", "F32", "expected I32 or I64");
  EXPECT_ERROR(f.to_f32("weights.b", std::vector<int64_t>{3, 2}), "mem.safetensors",
               "tensor 'weights.b' has shape [2, 3], expected [3, 2]");
  EXPECT_EQ(f.to_f32("weights.b", std::vector<int64_t>{2, 3}).size(), 6u);
  EXPECT_ERROR(f.info("nope"), "mem.safetensors: no tensor 'nope'");
  EXPECT_ERROR(f.raw("nope"), "no tensor 'nope'");
  EXPECT_ERROR(f.to_f32("nope"), "no tensor 'nope'");
  EXPECT_ERROR(f.metadata_value("imutext.config"), "mem.safetensors", "no metadata 'imutext.config'");
}

// --- rejection paths ---------------------------------------------------------------

const char* kOneTensor = R"({"x":{"dtype":"F32","shape":[2,2],"data_offsets":[0,16]}})";

TEST(SafeTensors, RejectsTruncatedFiles) {
  EXPECT_ERROR(parse({}), "mem.safetensors", "0 bytes", "too short");
  EXPECT_ERROR(parse(zeros(7)), "mem.safetensors", "7 bytes", "too short");
  const Bytes good = assemble(kOneTensor, zeros(16));
  ASSERT_NO_THROW(parse(good));
  // Cut inside the header: the claimed length runs past the end.
  const Bytes in_header(good.begin(), good.begin() + 8 + 20);
  const std::string len = "header length " + std::to_string(std::strlen(kOneTensor));
  EXPECT_ERROR(parse(in_header), "mem.safetensors", len, "past the end", "(20 bytes");
  // Cut inside the data: the tensor's offsets run past the data section.
  const Bytes in_data(good.begin(), good.end() - 5);
  EXPECT_ERROR(parse(in_data), "mem.safetensors", "tensor 'x'", "data_offsets [0, 16]",
               "past the data section (11 bytes");
}

TEST(SafeTensors, RejectsBadHeaderLength) {
  EXPECT_ERROR(parse(assemble(kOneTensor, zeros(16), 0)), "mem.safetensors", "header length is 0");
  const size_t h = std::strlen(kOneTensor);
  EXPECT_ERROR(parse(assemble(kOneTensor, zeros(16), h + 17)), "header length " + std::to_string(h + 17),
               "past the end", "(" + std::to_string(h + 16) + " bytes");
  EXPECT_ERROR(parse(assemble(kOneTensor, zeros(16), 0xFFFFFFFFFFFFFFFEull)), "header length 18446744073709551614",
               "past the end");
  // 2^64 - 1 written directly (assemble's default argument means "use the real size").
  Bytes b = assemble(kOneTensor, zeros(16));
  std::memset(b.data(), 0xFF, 8);
  EXPECT_ERROR(parse(b), "mem.safetensors", "header length 18446744073709551615", "past the end");
  // 2^63 and 2^32: no overflow in 8 + n either.
  EXPECT_ERROR(parse(assemble(kOneTensor, zeros(16), 1ull << 63)), "header length 9223372036854775808");
  EXPECT_ERROR(parse(assemble(kOneTensor, zeros(16), 1ull << 32)), "header length 4294967296");
}

TEST(SafeTensors, RejectsBadJson) {
  EXPECT_ERROR(parse(assemble(R"({"x": )")), "mem.safetensors", "header is not valid JSON");
  EXPECT_ERROR(parse(assemble(R"({"x":1} trailing)")), "header is not valid JSON");
  EXPECT_ERROR(parse(assemble("{\"\xff\xfe\":1}")), "header is not valid JSON");
  EXPECT_ERROR(parse(assemble("[1,2]")), "mem.safetensors", "header must be a JSON object, found an array");
  EXPECT_ERROR(parse(assemble("\"str\"")), "header must be a JSON object, found a string");
  EXPECT_ERROR(parse(assemble(R"({"a":{"dtype":"F32","shape":[],"data_offsets":[0,4]},)"
                              R"("a":{"dtype":"F32","shape":[],"data_offsets":[4,8]}})",
                              zeros(8))),
               "key 'a' twice");
  // Deep nesting is refused before it is built, not by overflowing the stack.
  std::string deep(200000, '[');
  EXPECT_ERROR(parse(assemble("{\"x\":" + deep)), "mem.safetensors", "nests deeper");
  // Trailing spaces (the writer's padding) are fine.
  EXPECT_NO_THROW(parse(assemble(std::string(kOneTensor) + "      ", zeros(16))));
}

TEST(SafeTensors, RejectsBadEntries) {
  auto one = [](const std::string& entry, size_t data = 16) {
    return parse(assemble(R"({"x":)" + entry + "}", zeros(data)));
  };
  EXPECT_ERROR(one("[1]"), "tensor 'x'", "entry must be an object, found an array");
  EXPECT_ERROR(one(R"({"dtype":"Q4","shape":[4],"data_offsets":[0,16]})"), "mem.safetensors", "tensor 'x'",
               "unknown dtype \"Q4\"", "expected one of F32");
  EXPECT_ERROR(one(R"({"dtype":7,"shape":[4],"data_offsets":[0,16]})"), "tensor 'x'", "dtype must be a string");
  EXPECT_ERROR(one(R"({"shape":[4],"data_offsets":[0,16]})"), "tensor 'x'", "missing 'dtype'");
  EXPECT_ERROR(one(R"({"dtype":"F32","data_offsets":[0,16]})"), "tensor 'x'", "missing 'shape'");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[4]})"), "tensor 'x'", "missing 'data_offsets'");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[4],"data_offsets":[0,16],"extra":1})"), "tensor 'x'",
               "unexpected key 'extra'");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[2,-2],"data_offsets":[0,16]})"), "tensor 'x'",
               "shape[1] must be a non-negative integer, found -2");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[2.5],"data_offsets":[0,16]})"), "tensor 'x'",
               "shape[0] must be a non-negative integer, found 2.5");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":["4"],"data_offsets":[0,16]})"), "tensor 'x'",
               "shape[0] must be a non-negative integer");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":4,"data_offsets":[0,16]})"), "tensor 'x'", "shape must be an array");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[18446744073709551615],"data_offsets":[0,16]})"), "tensor 'x'",
               "shape[0] must be a non-negative integer");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[4294967296,4294967296],"data_offsets":[0,16]})"), "tensor 'x'",
               "too many elements");
  EXPECT_ERROR(one(R"({"dtype":"F64","shape":[2305843009213693952],"data_offsets":[0,16]})"), "tensor 'x'",
               "too many elements");
  // A zero dimension makes huge others harmless.
  EXPECT_NO_THROW(one(R"({"dtype":"F32","shape":[0,9223372036854775807],"data_offsets":[0,0]})", 0));
  // Bytes no tensor covers are refused (a header length off by one still parses: the
  // JSON is space-padded): after the last tensor, and between two.
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[0],"data_offsets":[0,0]})", 16), "16 bytes after the last tensor");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[2],"data_offsets":[8,16]})", 16), "bytes [0, 8) belong to no tensor");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[4],"data_offsets":[0]})"), "tensor 'x'",
               "data_offsets must be [begin, end]");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[4],"data_offsets":[-4,12]})"), "tensor 'x'",
               "data_offsets must be [begin, end]");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[4],"data_offsets":[0,16.0]})"), "tensor 'x'",
               "data_offsets must be [begin, end]");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[0],"data_offsets":[16,0]})"), "tensor 'x'", "begin after end");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[4],"data_offsets":[8,24]})"), "mem.safetensors", "tensor 'x'",
               "data_offsets [8, 24]", "past the data section (16 bytes");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[4],"data_offsets":[18446744073709551600,18446744073709551615]})"),
               "tensor 'x'", "past the data section");
  EXPECT_ERROR(one(R"({"dtype":"F32","shape":[4],"data_offsets":[0,12]})"), "mem.safetensors", "tensor 'x'",
               "hold 12 bytes, expected 16", "[4]", "F32");
  EXPECT_ERROR(one(R"({"dtype":"F16","shape":[4],"data_offsets":[0,16]})"), "tensor 'x'", "hold 16 bytes, expected 8");
  EXPECT_ERROR(parse(assemble(R"({"":{"dtype":"F32","shape":[],"data_offsets":[0,4]}})", zeros(4))), "empty name");
}

TEST(SafeTensors, RejectsOverlapsAcceptsEmptyTensors) {
  const Bytes overlap = assemble(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                                 R"("b":{"dtype":"F32","shape":[2],"data_offsets":[4,12]}})",
                                 zeros(12));
  EXPECT_ERROR(parse(overlap), "mem.safetensors", "tensors 'a' [0, 8) and 'b' [4, 12) overlap");
  // The same range twice; and one tensor inside another.
  const Bytes same = assemble(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                              R"("b":{"dtype":"I32","shape":[2],"data_offsets":[0,8]}})",
                              zeros(8));
  EXPECT_ERROR(parse(same), "'a' [0, 8) and 'b' [0, 8) overlap");
  const Bytes inside = assemble(R"({"a":{"dtype":"F32","shape":[4],"data_offsets":[0,16]},)"
                                R"("b":{"dtype":"F32","shape":[1],"data_offsets":[16,20]},)"
                                R"("c":{"dtype":"U8","shape":[2],"data_offsets":[4,6]}})",
                                zeros(20));
  EXPECT_ERROR(parse(inside), "'a' [0, 16) and 'c' [4, 6) overlap");
  // Out of name order but disjoint, plus empty tensors anywhere: fine.
  const Bytes fine = assemble(R"({"z":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                              R"("a":{"dtype":"F32","shape":[2],"data_offsets":[8,16]},)"
                              R"("e":{"dtype":"F32","shape":[0],"data_offsets":[4,4]}})",
                              zeros(16));
  EXPECT_NO_THROW(parse(fine));
}

TEST(SafeTensors, RejectsBadMetadata) {
  EXPECT_ERROR(parse(assemble(R"({"__metadata__":[1]})")), "mem.safetensors",
               "__metadata__ must be an object, found an array");
  EXPECT_ERROR(parse(assemble(R"({"__metadata__":{"imutext.format":1}})")), "mem.safetensors",
               "__metadata__ 'imutext.format' must be a string, found a number");
  const SafeTensors ok = parse(assemble(R"({"__metadata__":{"a":"b"}})"));
  EXPECT_EQ(ok.metadata_value("a"), "b");
  EXPECT_TRUE(ok.names().empty());
  EXPECT_TRUE(parse(assemble(R"({"__metadata__":null})")).metadata().empty());
}

// --- corruption sweep --------------------------------------------------------------

// Touches every byte a successful parse hands out, so a wrong bound shows up (under
// ASan as an error, otherwise as a crash or garbage at worst).
void touch_all(const SafeTensors& f) {
  static volatile uint32_t sink;
  uint32_t acc = 0;
  for (const auto& n : f.names()) {
    for (std::byte b : f.raw(n)) acc += static_cast<uint8_t>(b);
    const DType t = f.info(n).dtype;
    if (t == DType::F32 || t == DType::F16 || t == DType::BF16) {
      EXPECT_EQ(f.to_f32(n).size(), static_cast<size_t>(f.info(n).numel()));
    } else if (t == DType::I32 || t == DType::I64) {
      try {
        (void)f.to_i32(n);
      } catch (const Error&) {  // I64 out of range after a flip
      }
    }
  }
  sink = acc;
}

TEST(SafeTensors, CorruptionSweepNeverCrashes) {
  SafeTensorsWriter w;
  w.add_f32("a.weight", {3, 2}, std::vector<float>{1, 2, 3, 4, 5, 6});
  w.add_i32("b", {2}, std::vector<int32_t>{-1, 1});
  w.add_f32("c", {1}, std::vector<float>{0.5f});
  w.set_metadata("imutext.format", "1");
  const Bytes good = w.bytes();
  uint64_t n;
  std::memcpy(&n, good.data(), 8);
  const size_t header_end = 8 + n;
  ASSERT_NO_THROW(touch_all(parse(good)));

  // The work is bounded by construction (cases, not seconds: a clock limit fails on a
  // loaded machine and measures speed in a test): every truncation of the header, a
  // third of the data cuts, 6 flips per header byte, 1000 random damages.
  const auto t0 = std::chrono::steady_clock::now();
  size_t loaded = 0, rejected = 0, cuts = 0;
  auto attempt = [&](const Bytes& b) {
    try {
      touch_all(parse(b));
      ++loaded;
    } catch (const Error&) {
      ++rejected;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "non-imutext exception: " << e.what();
    }
  };
  // Every truncation inside the length and header, and samples inside the data: the
  // file is then always invalid.
  for (size_t cut = 0; cut <= header_end; ++cut) {
    EXPECT_THROW(parse(Bytes(good.begin(), good.begin() + cut)), Error) << "cut at " << cut;
    ++cuts;
  }
  for (size_t cut = header_end + 1; cut < good.size(); cut += 3) {
    EXPECT_THROW(parse(Bytes(good.begin(), good.begin() + cut)), Error) << "cut at " << cut;
    ++cuts;
  }
  // Every header byte (and the length) flipped in several ways.
  for (size_t pos = 0; pos < header_end; ++pos) {
    for (uint8_t mask : {0x01, 0x02, 0x10, 0x20, 0x80, 0xFF}) {
      Bytes b = good;
      b[pos] ^= std::byte{mask};
      attempt(b);
    }
  }
  // Random multi-byte damage, and random bytes set to JSON punctuation.
  std::mt19937 rng(1234);
  const char punct[] = "{}[]\",:-0123456789e. ";
  for (int iter = 0; iter < 1000; ++iter) {
    Bytes b = good;
    const int k = 1 + static_cast<int>(rng() % 4);
    for (int j = 0; j < k; ++j) {
      const size_t pos = 8 + rng() % n;
      b[pos] = (iter % 2) ? std::byte(rng() & 0xFF) : std::byte(punct[rng() % (sizeof punct - 1)]);
    }
    attempt(b);
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GT(rejected, 0u);
  EXPECT_GT(loaded, 0u);  // e.g. flips inside the padding or the float data
  // Exactly the planned cases ran, and they stay few (each parses a file of ~300 bytes).
  EXPECT_EQ(cuts, header_end + 1 + (good.size() - header_end - 1 + 2) / 3);
  EXPECT_EQ(loaded + rejected, 6 * header_end + 1000);
  EXPECT_LT(cuts + loaded + rejected, 5000u);
  std::printf("corruption sweep: %zu cuts, %zu loaded, %zu rejected, %.3f s (not checked)\n", cuts, loaded, rejected,
              secs);
}

}  // namespace
}  // namespace imutext
