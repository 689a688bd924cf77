// Numerical hazards: weights and inputs at the edges of the float range and of the
// softmax. σ at its floor, all-equal attention logits (small and large), fully masked
// attention rows, non-orthonormal rotations and large readings must give finite
// outputs, the same in the fast graph (Session) and the plain engine; a window with a
// NaN or Inf reading is refused by both, naming frame and sensor.
#include <cmath>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "kernels/attention/attention.h"
#include "model/drivers/golden.h"
#include "model/graph/plain_graph.h"
#include "model/graph/session.h"
#include "model/io/safetensors.h"
#include "tests/support/test_util.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;
using Edit = std::function<void(const std::string& name, std::vector<float>& v)>;

// A committed tiny model with its tensors edited in memory (and, optionally, its
// config), loaded through Model::from_file.
struct Edited {
  std::unique_ptr<Model> model;
  std::shared_ptr<const CompiledModel> cm;
  std::vector<float> imu;  // the golden's window
  WindowLabels labels;     // bank-style labels (CLIP features), offline only
};

Edited edited(const std::string& stem, const Edit& edit, const std::function<void(nlohmann::json&)>& cfg_edit = {}) {
  const SafeTensors f = SafeTensors::open(kDir + "/" + stem + ".safetensors");
  SafeTensorsWriter w;
  for (const auto& name : f.names()) {
    std::vector<float> v = f.to_f32(name);
    if (edit) edit(name, v);
    w.add_f32(name, f.info(name).shape, v);
  }
  for (const auto& [k, v] : f.metadata()) w.set_metadata(k, v);
  if (cfg_edit) {
    auto j = nlohmann::json::parse(f.metadata_value("imutext.config"));
    cfg_edit(j);
    w.set_metadata("imutext.config", j.dump());
  }
  Edited e;
  e.model = std::make_unique<Model>(Model::from_file(SafeTensors::from_bytes(w.bytes(), stem + "(edited)")));
  e.cm = CompiledModel::compile(*e.model);
  const SafeTensors g = SafeTensors::open(kDir + "/" + stem + ".golden.safetensors");
  GoldenInputs in = read_golden_inputs(*e.model, g);
  e.imu = in.imu;
  if (in.has_labels) {
    e.labels = in.labels;
    e.labels.tokens.clear();
    e.labels.clip = g.to_f32("text.clip.out");
  }
  return e;
}

bool all_finite(const std::vector<float>& v) {
  for (float x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

void expect_finite(const WindowOutputs& o, const std::string& what) {
  EXPECT_TRUE(all_finite(o.sigma)) << what << ": sigma";
  EXPECT_TRUE(all_finite(o.head_out)) << what << ": head_out";
  EXPECT_TRUE(all_finite(o.rotmat)) << what << ": rotmat";
  if (o.has_sim) {
    EXPECT_TRUE(std::isfinite(o.sim)) << what << ": sim";
  }
}

// Session (1 and 2 threads) and the plain engine on e.imu: finite, and equal within
// the golden tolerances. Returns the plain outputs.
WindowOutputs run_both(const Edited& e, const std::string& what) {
  const WindowLabels* lb = e.model->config.offline() ? &e.labels : nullptr;
  const WindowOutputs plain = run_window_plain(*e.model, e.imu.data(), lb);
  expect_finite(plain, what + " (plain)");
  for (int threads : {1, 2}) {
    Session s(e.cm, {.threads = threads});
    const WindowOutputs& fast = s.run(e.imu.data(), lb);
    expect_finite(fast, what + " (session)");
    const auto a = window_output_tensors(e.model->config, fast), b = window_output_tensors(e.model->config, plain);
    for (size_t i = 0; i < a.size(); ++i) {
      const auto d = compare_tensor(a[i].name, a[i].shape, a[i].data.data(), b[i].data.data(),
                                    static_cast<int64_t>(b[i].data.size()));
      EXPECT_TRUE(d.ok) << what << ", " << threads << " threads: " << a[i].name << " rel_err " << d.rel_err;
    }
  }
  return plain;
}

bool ends_with(const std::string& s, std::string_view suffix) { return s.ends_with(suffix); }

const char* const kStems[] = {"tiny_online_stress", "tiny_offline_stress"};

// fc2 weights 0, bias -200: softplus(-200) underflows to 0, so σ is exactly the floor
// and u_k = 12·floor (the smallest divisor UGSA can see: logits ×~400 for 1e-4).
TEST(Hazards, SigmaAtItsFloor) {
  for (const char* stem : kStems) {
    const Edited e = edited(stem, [](const std::string& n, std::vector<float>& v) {
      if (n == "sensor.unc.fc2.weight") std::fill(v.begin(), v.end(), 0.f);
      if (n == "sensor.unc.fc2.bias") std::fill(v.begin(), v.end(), -200.f);
    });
    const WindowOutputs o = run_both(e, stem);
    const float floor = e.model->config.sigma_floor;
    for (float s : o.sigma) ASSERT_EQ(s, floor) << stem;
  }
}

// Every attention projection zero (qkv, rel_bias, cross q/kv): every logit of every
// row equal, softmax uniform over the keys a row may see (shift masks still apply).
// Then the same with q = k = a large constant (bias 1e3): equal logits of ~1e6·sqrt(dh),
// ~1e10 in UGSA with σ at its floor, which only the max subtraction keeps finite.
TEST(Hazards, AllEqualAttentionLogits) {
  for (float bias : {0.f, 1e3f}) {
    for (const char* stem : kStems) {
      const Edited e = edited(stem, [bias](const std::string& n, std::vector<float>& v) {
        const bool proj_in = n.find("attn.qkv.") != std::string::npos || n.find("xattn.q.") != std::string::npos ||
                             n.find("xattn.kv.") != std::string::npos;
        if (proj_in && ends_with(n, ".weight")) std::fill(v.begin(), v.end(), 0.f);
        if (proj_in && ends_with(n, ".bias")) std::fill(v.begin(), v.end(), bias);
        if (ends_with(n, "rel_bias")) std::fill(v.begin(), v.end(), 0.f);
        if (bias != 0 && n == "sensor.unc.fc2.weight") std::fill(v.begin(), v.end(), 0.f);
        if (bias != 0 && n == "sensor.unc.fc2.bias") std::fill(v.begin(), v.end(), -200.f);
      });
      run_both(e, std::string(stem) + ", qkv bias " + std::to_string(bias));
    }
  }
}

// A row whose every key is excluded (padding, causal mask) must give 0, not 0/0.
TEST(Hazards, FullyMaskedRowsGiveZeros) {
  const int L = 5, w = 16, heads = 2, T = 4, C = 16;
  std::mt19937 rng(7);
  std::normal_distribution<float> nd(0.f, 3.f);
  std::vector<float> qkv(L * 3 * w), q(T * C), kv(L * 2 * C);
  for (auto* v : {&qkv, &q, &kv})
    for (float& x : *v) x = nd(rng);
  const std::vector<uint8_t> none(L, 0);
  std::vector<float> out(L * w, 1.f), out_ref(L * w, 1.f);
  self_attention(qkv.data(), L, w, heads, false, none.data(), out.data(), 0, L);
  self_attention_ref(qkv.data(), L, w, heads, false, none.data(), out_ref.data());
  for (int i = 0; i < L * w; ++i) ASSERT_EQ(out[i], 0.f) << i;
  for (int i = 0; i < L * w; ++i) ASSERT_EQ(out_ref[i], 0.f) << i;
  std::vector<float> xo(T * C, 1.f), xo_ref(T * C, 1.f);
  cross_attention(q.data(), kv.data(), T, L, C, heads, none.data(), xo.data(), 0, T);
  cross_attention_ref(q.data(), kv.data(), T, L, C, heads, none.data(), xo_ref.data());
  for (int i = 0; i < T * C; ++i) ASSERT_EQ(xo[i], 0.f) << i;
  for (int i = 0; i < T * C; ++i) ASSERT_EQ(xo_ref[i], 0.f) << i;
  // Causal and padded: query 0 sees only key 0, which is padded -> row 0 is all zeros.
  std::vector<uint8_t> first_padded(L, 1);
  first_padded[0] = 0;
  self_attention(qkv.data(), L, w, heads, true, first_padded.data(), out.data(), 0, L);
  for (int d = 0; d < w; ++d) ASSERT_EQ(out[d], 0.f);
  for (float x : out) ASSERT_TRUE(std::isfinite(x));
}

// An offline window with no labels at all: text attention over the CLS alone.
TEST(Hazards, OfflineWindowWithoutLabels) {
  Edited e = edited("tiny_offline_stress", {});
  e.labels = WindowLabels{};
  e.labels.n = 0;
  run_both(e, "no labels");
}

// Non-orthonormal rotations and large but finite readings (the graph takes normalised
// input and does not check rotations: SPEC §1 makes that the preprocessing's job).
TEST(Hazards, NonOrthonormalRotationsAndLargeReadings) {
  for (const char* stem : kStems) {
    Edited e = edited(stem, {});
    std::mt19937 rng(11);
    for (float scale : {1.f, 30.f, 1e3f}) {
      std::uniform_real_distribution<float> ud(-scale, scale);
      for (float& x : e.imu) x = ud(rng);
      run_both(e, std::string(stem) + ", readings in ±" + std::to_string(scale));
    }
    // Constant window: every frame identical, every sensor identical.
    for (size_t i = 0; i < e.imu.size(); ++i) e.imu[i] = (i % 12) == 3 ? 1.f : 0.f;
    run_both(e, std::string(stem) + ", degenerate rotations");
  }
}

// A NaN or Inf reading: both engines refuse the window, naming frame, sensor and value;
// the session is unharmed.
TEST(Hazards, NonFiniteReadingIsRejectedNamingFrameAndSensor) {
  for (const char* stem : kStems) {
    const Edited e = edited(stem, {});
    const WindowLabels* lb = e.model->config.offline() ? &e.labels : nullptr;
    Session s(e.cm, {.threads = 2});
    const std::vector<float> good = s.run(e.imu.data(), lb).head_out;
    std::vector<float> bad = e.imu;
    bad[17 * 72 + 4 * 12 + 5] = std::nanf("");
    EXPECT_ERROR(s.run(bad.data(), lb), "frame 17", "sensor 4 (right wrist)", "rotation value 5", "NaN");
    EXPECT_ERROR(run_window_plain(*e.model, bad.data(), lb), "frame 17", "sensor 4 (right wrist)", "NaN");
    bad = e.imu;
    bad[(e.model->config.frames - 1) * 72 + 1] = -INFINITY;
    EXPECT_ERROR(s.run(bad.data(), lb), "frame " + std::to_string(e.model->config.frames - 1), "sensor 0 (root/pelvis)",
                 "acceleration value 1", "infinite");
    EXPECT_ERROR(run_window_plain(*e.model, bad.data(), lb), "sensor 0 (root/pelvis)", "infinite");
    EXPECT_EQ(s.run(e.imu.data(), lb).head_out, good) << stem;
  }
}

TEST(Hazards, NonFiniteLabelTimeIsRejected) {
  const Edited e = edited("tiny_offline_stress", {});
  WindowLabels lb = e.labels;
  ASSERT_GT(lb.n, 0);
  lb.time[0] = NAN;
  Session s(e.cm, {.threads = 1});
  EXPECT_ERROR(s.run(e.imu.data(), &lb), "label 0", "non-finite time");
  EXPECT_ERROR(run_window_plain(*e.model, e.imu.data(), &lb), "label 0", "non-finite time");
}

// Finite input, weights that overflow float: every head.fc2 weight 3e38 makes head_out
// infinite. Neither engine returns the non-finite pose: both refuse the window naming
// the output (sigma comes first and is still finite, so head_out is named).
TEST(Hazards, OverflowingOutputIsRefusedNamingTheOutput) {
  for (const char* stem : kStems) {
    const Edited e = edited(stem, [](const std::string& name, std::vector<float>& v) {
      if (name == "head.fc2.weight")
        for (float& x : v) x = 3e38f;
    });
    const WindowLabels* lb = e.model->config.offline() ? &e.labels : nullptr;
    for (int threads : {1, 2}) {
      Session s(e.cm, {.threads = threads});
      EXPECT_ERROR(s.run(e.imu.data(), lb), "output 'head_out' frame", "overflow") << stem;
    }
    EXPECT_ERROR(run_window_plain(*e.model, e.imu.data(), lb), "output 'head_out' frame", "overflow") << stem;
  }
}

}  // namespace
}  // namespace imutext
