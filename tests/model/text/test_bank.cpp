// Label banks (SPEC §5): the Python builder's file, read by the engine, gives the same
// features as the CLIP tower; bad banks are refused with a reason.
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "model/drivers/golden.h"
#include "model/text/bank.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;

TEST(Bank, BuilderFeaturesEqualGoldenTowerOutput) {
  const std::string bank = kDir + "/base_offline.bank.safetensors";
  if (!std::filesystem::exists(bank)) GTEST_SKIP() << "no " << bank << " (made by command 1)";
  const Model m = Model::load(kDir + "/base_offline.safetensors");
  const LabelBank b = LabelBank::load(bank, m);
  const SafeTensors g = SafeTensors::open(kDir + "/base_offline.golden.safetensors");
  const auto labels = nlohmann::json::parse(g.metadata_value("imutext.golden"))["labels"];
  const std::vector<float> clip = g.to_f32("text.clip.out");
  const int w = m.config.text->width;
  ASSERT_EQ(static_cast<int64_t>(clip.size()), static_cast<int64_t>(labels.size()) * w);
  for (size_t i = 0; i < labels.size(); ++i) {
    const auto f = b.find(labels[i].get<std::string>());
    ASSERT_EQ(f.size(), static_cast<size_t>(w)) << labels[i];
    const auto d = compare_tensor("bank", {w}, f.data(), clip.data() + i * w, w);
    EXPECT_LT(d.rel_err, 1e-4) << labels[i];
  }
  EXPECT_TRUE(b.find("no such label").empty());
}

TEST(Bank, RefusesBankOfOtherModelOrShape) {
  const std::string dir = std::filesystem::temp_directory_path().string();
  if (!std::filesystem::exists(kDir + "/tiny_offline_stress.safetensors")) GTEST_SKIP() << "no tiny model";
  const Model m = Model::load(kDir + "/tiny_offline_stress.safetensors");
  const int w = m.config.text->width;
  auto write = [&](const std::string& name, int64_t K, int64_t width, const std::string& labels,
                   const std::string& digest) {
    SafeTensorsWriter wr;
    std::vector<float> f(static_cast<size_t>(K * width), 0.5f);
    wr.add_f32("bank.features", {K, width}, f);
    wr.set_metadata("imutext.format", "1");
    wr.set_metadata("imutext.bank_labels", labels);
    if (!digest.empty()) wr.set_metadata("imutext.clip_digest", digest);
    wr.write(dir + "/" + name);
    return dir + "/" + name;
  };
  auto message = [&](const std::string& path) {
    try {
      LabelBank::load(path, m);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(LabelBank::load(write("ok.bank", 2, w, R"(["a","b"])", m.clip_digest), m).size(), 2u);
  EXPECT_NE(message(write("digest.bank", 2, w, R"(["a","b"])", std::string(64, '0'))).find("does not match"),
            std::string::npos);
  EXPECT_NE(message(write("width.bank", 2, w + 1, R"(["a","b"])", "")).find("expected [K, 32]"), std::string::npos);
  EXPECT_NE(message(write("count.bank", 2, w, R"(["a"])", "")).find("JSON array of 2"), std::string::npos);
  EXPECT_NE(message(write("dup.bank", 2, w, R"(["a","a"])", "")).find("appears twice"), std::string::npos);
  EXPECT_NE(message(write("json.bank", 2, w, R"(["a",)", "")).find("not valid JSON"), std::string::npos);
}

}  // namespace
}  // namespace imutext
