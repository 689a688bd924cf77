// What a fast-engine session keeps resident: the plan runs from its
// packed buffer alone, so after packing the weights file's pages are released and
// stay released while windows run; the plain engine still reads the (re-faulted)
// file. Residency is read from /proc/self/smaps, per mapping.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <span>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "model/drivers/golden.h"
#include "model/graph/clip.h"
#include "model/graph/session.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;

// Resident bytes of the mapping that starts at `base` (smaps "Rss:"), -1 if none.
long resident_bytes(const void* base) {
  std::ifstream f("/proc/self/smaps");
  std::string line;
  bool in = false;
  while (std::getline(f, line)) {
    uintptr_t lo = 0, hi = 0;
    if (std::sscanf(line.c_str(), "%lx-%lx ", &lo, &hi) == 2 && line.find('-') < 17) {
      in = lo == reinterpret_cast<uintptr_t>(base);
    } else if (in && line.starts_with("Rss:")) {
      long kb = -1;
      std::sscanf(line.c_str(), "Rss: %ld kB", &kb);
      return kb * 1024;
    }
  }
  return -1;
}

// The committed tiny files are F16 (converted to heap copies at load); an F32 rewrite
// of one is what Model::load views in place. Same values: its golden still applies.
std::string f32_copy(const std::string& stem) {
  const SafeTensors src = SafeTensors::open(kDir + "/" + stem + ".safetensors");
  SafeTensorsWriter w;
  for (const auto& n : src.names()) w.add_f32(n, src.info(n).shape, src.to_f32(n));
  for (const auto& [k, v] : src.metadata()) w.set_metadata(k, v);
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("imutext_memory_" + stem + "_" + std::to_string(::getpid()) + ".safetensors"))
                               .string();
  w.write(path);
  return path;
}

struct F32Model {
  std::string path;
  Model model;
  F32Model(const std::string& stem) : path(f32_copy(stem)), model(Model::load(path)) {}
  ~F32Model() { std::filesystem::remove(path); }
};

bool inside(const void* p, std::span<const std::byte> r) {
  const auto* b = static_cast<const std::byte*>(p);
  return p && b >= r.data() && b < r.data() + r.size();
}

// Every pointer an op keeps (its constants and packed panels) that points into `file`.
std::vector<std::string> pointers_into(const plan::Plan& p, std::span<const std::byte> file) {
  std::vector<std::string> hits;
  for (size_t i = 0; i < p.ops.size(); ++i) {
    const plan::Op& o = p.ops[i];
    const std::pair<const char*, const void*> ptrs[] = {{"c[0]", o.c[0]}, {"c[1]", o.c[1]}, {"w", o.w.data}};
    for (const auto& [what, ptr] : ptrs)
      if (inside(ptr, file)) hits.push_back("op " + std::to_string(i) + " (" + o.label + ")." + what);
  }
  return hits;
}

TEST(Memory, PlanHoldsNoPointerIntoTheWeightsFile) {
  for (const char* stem : {"tiny_online_stress", "tiny_offline_stress"}) {
    const F32Model f(stem);
    const std::span<const std::byte> file = f.model.params.source();
    ASSERT_FALSE(file.empty()) << stem << ": Model::load did not keep the mapping";
    // The check can fail: the parameters themselves are views into the file.
    ASSERT_TRUE(inside(f.model.params.ptr("sensor.embed.weight"), file)) << stem;
    ASSERT_TRUE(inside(f.model.params.ptr("head.fc1.weight"), file)) << stem;
    const auto cm = CompiledModel::compile(f.model);
    EXPECT_EQ(pointers_into(cm->plan(), file), std::vector<std::string>{}) << stem;
    if (f.model.params.has_clip()) {
      // The CLIP token table alone is read from the file, row by row (clip.cpp says why).
      const ClipTower t(f.model, 1);
      EXPECT_EQ(pointers_into(t.plan(), file), std::vector<std::string>{"op 0 (text.clip.embedding).c[0]"}) << stem;
    }
  }
}

// Loading scans every tensor and packing reads every weight, both out of the file
// (SafeTensors::read): neither makes a page of the mapping resident. Read through the
// mapping, one touch can map far more than its page (a whole large folio).
TEST(Memory, LoadingAndReadingMapNoPageOfTheFile) {
  for (const char* stem : {"tiny_online_stress", "tiny_offline_stress"}) {
    const F32Model f(stem);
    const void* base = f.model.params.source().data();
    EXPECT_EQ(resident_bytes(base), 0) << stem << ": Model::load left pages resident";
    std::vector<float> scratch;
    const size_t n = f.model.params.size("head.fc1.weight");
    const std::vector<float> read = [&] {
      const auto r = f.model.params.read("head.fc1.weight", 0, n, scratch);
      return std::vector<float>(r.begin(), r.end());
    }();
    EXPECT_EQ(resident_bytes(base), 0) << stem << ": Params::read went through the mapping";
    const auto view = f.model.params.get("head.fc1.weight");  // the mapping itself
    EXPECT_TRUE(std::equal(read.begin(), read.end(), view.begin(), view.end())) << stem;
    EXPECT_GT(resident_bytes(base), 0) << stem << ": reading the view did not fault a page in";
  }
}

// After compile the file is not resident; running windows does not bring it back;
// the fast and the plain engine both still match the PyTorch golden.
TEST(Memory, ReleasedFileStaysReleasedAndMatchesGolden) {
  for (const char* stem : {"tiny_online_stress", "tiny_offline_stress"}) {
    const F32Model f(stem);
    const Model& m = f.model;
    const void* base = m.params.source().data();
    const SafeTensors g = SafeTensors::open(kDir + "/" + stem + ".golden.safetensors");
    const GoldenInputs in = read_golden_inputs(m, g);
    WindowLabels bank = in.labels;  // features as a bank gives them: no tower involved
    if (in.has_labels) bank.tokens.clear(), bank.clip = g.to_f32("text.clip.out");
    // The mapping is read-only and private: released pages are file pages, not lost.
    for (float v : m.params.get("head.fc2.weight")) ASSERT_TRUE(std::isfinite(v));
    EXPECT_GT(resident_bytes(base), 0) << stem << ": reading a view did not fault the page in";
    const auto cm = CompiledModel::compile(m);
    EXPECT_EQ(resident_bytes(base), 0) << stem << ": pages left resident after packing";
    Session s(cm, {.threads = 2});
    const WindowLabels* lb = in.has_labels ? &bank : nullptr;
    for (int i = 0; i < 3; ++i) s.run(in.imu.data(), lb);
    EXPECT_EQ(resident_bytes(base), 0) << stem << ": the fast engine read the file";
    const WindowOutputs& o = s.run(in.imu.data(), lb);
    int compared = 0;
    for (const auto& t : window_output_tensors(m.config, o)) {
      if (!g.has(t.name)) continue;
      const auto ref = g.to_f32(t.name, t.shape);
      const auto d = compare_tensor(t.name, t.shape, t.data.data(), ref.data(), static_cast<int64_t>(ref.size()));
      EXPECT_TRUE(d.ok) << stem << " " << t.name << ": rel_err " << d.rel_err;
      ++compared;
    }
    EXPECT_GE(compared, 6) << stem;
    // The plain engine re-faults the released pages and reads the file's bytes.
    for (const auto& d : validate_plain(m, g)) EXPECT_TRUE(d.ok) << stem << " plain " << d.name << ": " << d.rel_err;
    EXPECT_GT(resident_bytes(base), 0) << stem;
    m.params.release_all();
    EXPECT_EQ(resident_bytes(base), 0) << stem;
  }
}

// A 16-bit file (the committed tiny ones are F16): the fast engine packs from the
// file's bytes, converting a chunk at a time, so no F32 copy of a weight is kept; the
// plain engine converts each tensor once when it first reads it.
TEST(Memory, SixteenBitFileIsConvertedOnlyForThePlainEngine) {
  for (const char* stem : {"tiny_online_stress", "tiny_offline_stress"}) {
    const Model m = Model::load(kDir + "/" + stem + ".safetensors");
    ASSERT_EQ(SafeTensors::open(kDir + "/" + stem + ".safetensors").info("head.fc1.weight").dtype, DType::F16);
    EXPECT_EQ(m.params.converted_bytes(), 0u) << stem;
    const SafeTensors g = SafeTensors::open(kDir + "/" + stem + ".golden.safetensors");
    const GoldenInputs in = read_golden_inputs(m, g);
    WindowLabels bank = in.labels;
    if (in.has_labels) bank.tokens.clear(), bank.clip = g.to_f32("text.clip.out");
    Session s(CompiledModel::compile(m), {.threads = 1, .clip_tower = false});
    const WindowOutputs& o = s.run(in.imu.data(), in.has_labels ? &bank : nullptr);
    const auto ref = g.to_f32("head.out");
    const auto d = compare_tensor("head.out", {m.config.frames, m.config.head_out()}, o.head_out.data(), ref.data(),
                                  static_cast<int64_t>(ref.size()));
    EXPECT_TRUE(d.ok) << stem << ": " << d.rel_err;
    // Only the small tensors folded into tables at build time (positions, biases,
    // attention bias tables) were converted for good.
    const size_t all = m.params.count() * sizeof(float);
    EXPECT_LT(m.params.converted_bytes(), all / 20) << stem << ": " << m.params.converted_bytes() << " of " << all;
    for (const auto& t : validate_plain(m, g)) EXPECT_TRUE(t.ok) << stem << " plain " << t.name;
    EXPECT_EQ(m.params.converted_bytes(), all) << stem;
  }
}

// Packing in chunks of rows (each chunk's pages released) gives the panels packing
// the whole weight gives; base_online has Linears of several chunks.
TEST(Memory, ChunkedPackingEqualsWholePacking) {
  int compared = 0, chunked = 0;
  for (const char* stem : {"tiny_online_stress", "base_online"}) {
    if (!std::filesystem::exists(kDir + "/" + std::string(stem) + ".safetensors")) continue;
    const Model m = Model::load(kDir + "/" + std::string(stem) + ".safetensors");
    const auto cm = CompiledModel::compile(m);
    for (const plan::Op& o : cm->plan().ops) {
      if (o.code != plan::OpCode::kLinear || !m.params.has(o.label + ".weight")) continue;
      const Isa isa = cm->isa();
      AlignedFloats whole(gemm_packed_floats(o.N, o.K, isa, cm->precision()));
      gemm_pack(m.params.ptr(o.label + ".weight"), o.bias ? m.params.ptr(o.label + ".bias") : nullptr, o.N, o.K, isa,
                whole.data(), cm->precision());
      EXPECT_TRUE(std::equal(whole.data(), whole.data() + whole.size(), o.w.data)) << stem << " " << o.label;
      ++compared;
      chunked += static_cast<size_t>(o.N) * o.K > 65536;
    }
  }
  EXPECT_GT(compared, 10);
  if (chunked == 0) GTEST_SKIP() << "no Linear of several chunks checked (base_online is made by command 1)";
}

// SessionOptions::clip_tower = false: no tower is made (what `imutext run --mode
// offline` and `eval` use: the driver gives features); features still match the
// golden, token labels are refused with the reason.
TEST(Memory, SessionWithoutTowerTakesFeaturesOnly) {
  const Model m = Model::load(kDir + "/tiny_offline_stress.safetensors");
  const SafeTensors g = SafeTensors::open(kDir + "/tiny_offline_stress.golden.safetensors");
  const GoldenInputs in = read_golden_inputs(m, g);
  ASSERT_TRUE(m.params.has_clip());
  const auto cm = CompiledModel::compile(m);
  Session with(cm, {.threads = 1}), without(cm, {.threads = 1, .clip_tower = false});
  WindowLabels bank = in.labels;
  bank.tokens.clear(), bank.clip = g.to_f32("text.clip.out");
  const std::vector<float> a = with.run(in.imu.data(), &in.labels).head_out;  // through the tower
  EXPECT_EQ(without.run(in.imu.data(), &bank).head_out, with.run(in.imu.data(), &bank).head_out);
  const auto ref = g.to_f32("head.out");
  const auto d = compare_tensor("head.out", {m.config.frames, m.config.head_out()}, a.data(), ref.data(),
                                static_cast<int64_t>(ref.size()));
  EXPECT_TRUE(d.ok) << d.rel_err;
  try {
    without.run(in.imu.data(), &in.labels);
    ADD_FAILURE() << "token labels ran without a tower";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("without its CLIP tower"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace imutext
