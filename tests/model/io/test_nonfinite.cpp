// NaN or Inf in a weights file or a label bank is refused at load, naming the file,
// the tensor and the first bad element: before, it surfaced only
// later, as an output error blaming overflow.
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "model/io/params.h"
#include "model/io/safetensors.h"
#include "model/text/bank.h"
#include "tests/support/test_util.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;

// The file at `path` rewritten in F32 with `bad` put at element `index` of `tensor`.
std::vector<std::byte> poisoned(const std::string& path, const std::string& tensor, size_t index, float bad) {
  const SafeTensors f = SafeTensors::open(path);
  SafeTensorsWriter w;
  for (const auto& [k, v] : f.metadata()) w.set_metadata(k, v);
  for (const auto& n : f.names()) {
    std::vector<float> v = f.to_f32(n);
    if (n == tensor) v.at(index) = bad;
    w.add_f32(n, f.info(n).shape, v);
  }
  return w.bytes();
}

TEST(NonFinite, CleanRewriteLoads) {
  // The rewrite itself is harmless: without a bad value the model loads.
  const auto b = poisoned(kDir + "/tiny_online_default.safetensors", "", 0, 0.f);
  EXPECT_NO_THROW(Model::from_file(SafeTensors::from_bytes(b, "clean.safetensors")));
}

TEST(NonFinite, NaNInWeightsRefusedAtLoad) {
  const auto b = poisoned(kDir + "/tiny_online_default.safetensors", "head.fc2.weight", 7,
                          std::numeric_limits<float>::quiet_NaN());
  EXPECT_TRUE(throws_with([&] { Model::from_file(SafeTensors::from_bytes(b, "nan.safetensors")); },
                          {"nan.safetensors", "'head.fc2.weight'", "element 7", "NaN"}));
}

TEST(NonFinite, InfInWeightsRefusedAtLoad) {
  const auto b = poisoned(kDir + "/tiny_online_default.safetensors", "sensor.blocks.0.attn.qkv.bias", 3,
                          -std::numeric_limits<float>::infinity());
  EXPECT_TRUE(throws_with([&] { Model::from_file(SafeTensors::from_bytes(b, "inf.safetensors")); },
                          {"inf.safetensors", "'sensor.blocks.0.attn.qkv.bias'", "element 3", "-Inf"}));
}

TEST(NonFinite, NaNInClipWeightsRefusedAtLoad) {
  const auto b = poisoned(kDir + "/tiny_offline_stress.safetensors", "text.clip.positional_embedding", 11,
                          std::numeric_limits<float>::infinity());
  EXPECT_TRUE(throws_with([&] { Model::from_file(SafeTensors::from_bytes(b, "clip.safetensors")); },
                          {"clip.safetensors", "'text.clip.positional_embedding'", "element 11", "Inf"}));
}

TEST(NonFinite, BankFeaturesRefusedAtLoad) {
  const Model m = Model::load(kDir + "/tiny_offline_stress.safetensors");
  const int w = m.config.text->width;
  auto bank = [&](float bad, size_t at) {
    std::vector<float> feat(3 * w, 0.25f);
    feat.at(at) = bad;
    SafeTensorsWriter b;
    b.set_metadata("imutext.format", "1");
    b.set_metadata("imutext.bank_labels", "[\"a\",\"b\",\"c\"]");
    b.add_f32("bank.features", {3, w}, feat);
    return b.bytes();
  };
  EXPECT_NO_THROW(LabelBank::from_file(SafeTensors::from_bytes(bank(0.5f, 0), "ok.bank.safetensors"), m));
  const size_t at = w + 2;  // row 1 ("b"), column 2
  EXPECT_TRUE(throws_with(
      [&] {
        LabelBank::from_file(
            SafeTensors::from_bytes(bank(std::numeric_limits<float>::quiet_NaN(), at), "nan.bank.safetensors"), m);
      },
      {"nan.bank.safetensors", "'bank.features'", "element " + std::to_string(at), "NaN", "'b'"}));
}

}  // namespace
}  // namespace imutext
