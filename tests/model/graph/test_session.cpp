// The planned graph (Session): goldens, determinism across thread counts and runs,
// no heap allocation in run(), concurrent sessions sharing one model.
#include <malloc.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <new>
#include <set>
#include <string>
#include <string_view>
#include <thread>
#include <tuple>
#include <vector>

#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include "model/drivers/golden.h"
#include "model/drivers/stream.h"
#include "model/graph/session.h"
#include "model/io/safetensors.h"
#include "tests/support/alloc_count.h"
#include "tests/support/test_util.h"

// ---- allocation counting: every allocator entry point of this binary (tests/support/alloc_count.h)
namespace {
using imutext::test::g_allocs;
using imutext::test::g_counting;
constexpr bool kCounting = imutext::test::kAllocCounting;
}  // namespace
#define EXPECT_NO_ALLOCS() \
  if (kCounting) EXPECT_EQ(g_allocs.load(), 0)
#define SKIP_IF_NOT_COUNTED() \
  if (!kCounting) GTEST_SKIP() << "allocation hooks are off under the sanitizers (the Release suite counts)"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;

struct Loaded {
  Model model;
  SafeTensors golden;
  GoldenInputs in;
};

Loaded load(const std::string& stem) {
  Model m = Model::load(kDir + "/" + stem + ".safetensors");
  SafeTensors g = SafeTensors::open(kDir + "/" + stem + ".golden.safetensors");
  GoldenInputs in = read_golden_inputs(m, g);
  return {std::move(m), std::move(g), std::move(in)};
}

bool have(const std::string& stem) {
  return std::filesystem::exists(kDir + "/" + stem + ".golden.safetensors") &&
         std::filesystem::exists(kDir + "/" + stem + ".safetensors");
}

// Labels as a bank supplies them (CLIP features), from the golden's own tower output,
// so the Session's text path is checked without the plain CLIP tower.
WindowLabels bank_labels(const Loaded& l) {
  WindowLabels b = l.in.labels;
  b.tokens.clear();
  b.clip = l.golden.to_f32("text.clip.out");
  return b;
}

// Compares every output the session produced with the golden; returns how many
// tensors it compared. One failure when the comparison is short: an output the golden
// lacks, or an output the golden holds that the session did not produce (so it can
// never shrink to comparing nothing).
int expect_matches_golden(const Loaded& l, const WindowOutputs& o) {
  static const char* const kOutputs[] = {
      "sigma", "head.out",          "pos",          "root_vel",          "rot6d",          "rotmat",
      "sim",   "head.out_smoothed", "pos_smoothed", "root_vel_smoothed", "rot6d_smoothed", "rotmat_smoothed"};
  std::set<std::string> produced;
  std::string lacks, unproduced;
  int compared = 0;
  for (const auto& t : window_output_tensors(l.model.config, o)) {
    produced.insert(t.name);
    if (!l.golden.has(t.name)) {
      lacks += " " + t.name;
      continue;
    }
    const auto ref = l.golden.to_f32(t.name, t.shape);
    const auto d = compare_tensor(t.name, t.shape, t.data.data(), ref.data(), static_cast<int64_t>(ref.size()));
    EXPECT_TRUE(d.ok) << t.name << ": rel_err " << d.rel_err << " tol " << d.tolerance;
    ++compared;
  }
  for (const char* name : kOutputs)
    if (l.golden.has(name) && !produced.contains(name)) unproduced += std::string(" ") + name;
  if (compared == 0 || !lacks.empty() || !unproduced.empty())
    ADD_FAILURE() << "compared " << compared << " of " << produced.size() << " outputs with the golden"
                  << (lacks.empty() ? "" : "; the golden lacks:") << lacks
                  << (unproduced.empty() ? "" : "; not produced but in the golden:") << unproduced;
  return compared;
}

// Every golden, 1 and 2 threads, on each ISA the machine has: the ISA given to compile
// applies to every kernel family (test_plan.cpp checks each op's variant).
class SessionGolden : public ::testing::TestWithParam<std::tuple<std::string, int, Isa>> {};

TEST_P(SessionGolden, MatchesReference) {
  const auto [stem, threads, isa] = GetParam();
  if (!isa_supported(isa)) GTEST_SKIP() << isa_name(isa) << " not supported on this machine";
  if (!have(stem)) GTEST_SKIP() << "no " << stem << " golden (base files are made by command 1)";
  const Loaded l = load(stem);
  Session s(CompiledModel::compile(l.model, isa), {.threads = threads});
  const WindowLabels bank = l.in.has_labels ? bank_labels(l) : WindowLabels{};
  // sigma, head.out, pos, root_vel, rot6d, rotmat; offline also sim and the 5 smoothed
  const int outputs = l.model.config.offline() ? 12 : 6;
  EXPECT_EQ(expect_matches_golden(l, s.run(l.in.imu.data(), l.in.has_labels ? &bank : nullptr)), outputs);
  if (l.in.has_labels)  // and from token ids (the plain CLIP tower feeds the session)
    EXPECT_EQ(expect_matches_golden(l, s.run(l.in.imu.data(), &l.in.labels)), outputs);
}

INSTANTIATE_TEST_SUITE_P(All, SessionGolden,
                         ::testing::Combine(::testing::Values("tiny_online_default", "tiny_online_stress",
                                                              "tiny_offline_default", "tiny_offline_stress",
                                                              "base_online", "base_online_stress", "base_offline"),
                                            ::testing::Values(1, 2), ::testing::ValuesIn(kAllIsas)),
                         [](const auto& info) {
                           return std::get<0>(info.param) + "_t" + std::to_string(std::get<1>(info.param)) + "_" +
                                  std::string(isa_name(std::get<2>(info.param)));
                         });

// The tiny files are committed: missing is a failure. base_online is made by command
// 1: missing, the others are still checked and the test reports itself skipped.
TEST(Session, BitIdenticalAcrossThreadCountsAndRuns) {
  int checked = 0;
  std::string not_checked;
  for (const char* stem : {"tiny_online_stress", "tiny_offline_stress", "base_online"}) {
    if (!have(stem)) {
      if (std::string_view(stem).starts_with("tiny_"))
        ADD_FAILURE() << "no " << stem << " (committed under weights/)";
      else
        not_checked += std::string(" ") + stem;
      continue;
    }
    ++checked;
    const Loaded l = load(stem);
    const auto cm = CompiledModel::compile(l.model);
    const WindowLabels bank = l.in.has_labels ? bank_labels(l) : WindowLabels{};
    const WindowLabels* lb = l.in.has_labels ? &bank : nullptr;
    Session one(cm, {.threads = 1}), two(cm, {.threads = 2, .adapt_threads = false});
    // 3 threads: frame shares (27/27/26) that differ from the row shares; no spin: every
    // wait sleeps and is woken (model/graph/team.h).
    Session three(cm, {.threads = 3, .spin_us = 0, .adapt_threads = false});
    const WindowOutputs a = one.run(l.in.imu.data(), lb);
    const WindowOutputs b = two.run(l.in.imu.data(), lb);
    const WindowOutputs c = two.run(l.in.imu.data(), lb);
    const WindowOutputs d = three.run(l.in.imu.data(), lb);
    EXPECT_EQ(a.head_out, b.head_out) << stem;
    EXPECT_EQ(a.sigma, b.sigma) << stem;
    EXPECT_EQ(a.rotmat, b.rotmat) << stem;
    EXPECT_EQ(a.sim, b.sim) << stem;
    EXPECT_EQ(b.head_out, c.head_out) << stem;
    EXPECT_EQ(a.head_out, d.head_out) << stem << ", 3 threads";
    EXPECT_EQ(a.sigma, d.sigma) << stem << ", 3 threads";
    EXPECT_EQ(a.sim, d.sim) << stem << ", 3 threads";
  }
  EXPECT_GE(checked, 2) << "models compared";
  if (!not_checked.empty()) GTEST_SKIP() << "not checked (made by command 1):" << not_checked;
}

// A missing barrier shows as an output that differs now and then (a race between two
// ops that share a buffer): many runs on 2 and 3 threads, each bit for bit the
// 1-thread one. Under TSan (tools/sanitize.sh) a single run suffices to report it. The
// base model is the one whose sensor encoder and stage 0 are split by frames with
// buffers laid out differently from op to op (the first version of the by-frames
// derivation missed that, and this test caught it 2 times in 15 on AVX2).
TEST(Session, ManyRunsOnSeveralThreadsAreBitIdentical) {
  if (!have("base_online")) GTEST_SKIP() << "no base_online (made by command 1)";
  const Loaded l = load("base_online");
  for (Isa isa : kAllIsas) {
    if (!isa_supported(isa)) continue;
    const auto cm = CompiledModel::compile(l.model, isa);
    Session one(cm, {.threads = 1});
    const WindowOutputs ref = one.run(l.in.imu.data());
    for (int threads : {2, 3}) {
      Session s(cm, {.threads = threads, .adapt_threads = false});  // every run on all threads, even on a busy machine
      int differ = 0;
      for (int r = 0; r < 8; ++r) {
        const WindowOutputs& o = s.run(l.in.imu.data());
        differ += o.head_out != ref.head_out || o.sigma != ref.sigma;
      }
      EXPECT_EQ(differ, 0) << isa_name(isa) << ", " << threads << " threads: runs that differ from 1 thread";
    }
  }
}

TEST(Session, RunAllocatesNothing) {
  for (const char* stem : {"tiny_online_stress", "tiny_offline_stress"}) {
    if (!have(stem)) GTEST_SKIP() << "no " << stem;
    const Loaded l = load(stem);
    const WindowLabels bank = l.in.has_labels ? bank_labels(l) : WindowLabels{};
    const WindowLabels* lb = l.in.has_labels ? &bank : nullptr;
    for (int threads : {1, 2}) {
      Session s(CompiledModel::compile(l.model), {.threads = threads});
      for (int i = 0; i < 10; ++i) s.run(l.in.imu.data(), lb);  // warm-up (OpenMP pool)
      g_allocs = 0;
      g_counting = true;
      for (int i = 0; i < 1000; ++i) s.run(l.in.imu.data(), lb);
      g_counting = false;
      EXPECT_NO_ALLOCS() << stem << ", " << threads << " threads";
    }
  }
  SKIP_IF_NOT_COUNTED();
}

// SessionOptions::reuse_text: a window with the previous window's text inputs skips the
// text encoder and gives the bits of a session that computes every window whole; a
// change in any input (a time, a group, one CLIP value, the label count) recomputes it.
// The reuses are counted, so the comparison is known to cover the skipped path; the
// runs, hits and misses alike, allocate nothing.
TEST(Session, TextReuseGivesTheWholeWindowsBits) {
  const char* stem = "tiny_offline_stress";
  if (!have(stem)) GTEST_SKIP() << "no " << stem;
  const Loaded l = load(stem);
  const auto cm = CompiledModel::compile(l.model);
  const WindowLabels bank = bank_labels(l);
  ASSERT_GE(bank.n, 2);
  std::vector<float> imu2 = l.in.imu;
  for (size_t i = 0; i < imu2.size(); ++i) imu2[i] += 0.05f * std::sin(0.1f * static_cast<float>(i));
  WindowLabels moved = bank, regrouped = bank, touched = bank, fewer = bank;
  moved.time[1] += 1.f;
  regrouped.group[0] = 1 - regrouped.group[0];
  touched.clip[bank.clip.size() / 2] = std::nextafter(touched.clip[bank.clip.size() / 2], 1e9f);
  fewer.n = bank.n - 1;
  fewer.group.pop_back(), fewer.time.pop_back();
  fewer.clip.resize(fewer.clip.size() / bank.n * fewer.n);
  // (window, labels, reused?)
  const std::vector<std::tuple<const float*, const WindowLabels*, bool>> steps = {
      {l.in.imu.data(), &bank, false}, {imu2.data(), &bank, true},           {imu2.data(), &moved, false},
      {imu2.data(), &moved, true},     {l.in.imu.data(), &regrouped, false}, {l.in.imu.data(), &touched, false},
      {imu2.data(), &fewer, false},    {l.in.imu.data(), &fewer, true},      {l.in.imu.data(), &bank, false}};
  for (int threads : {1, 2}) {
    Session reuse(cm, {.threads = threads, .adapt_threads = false});
    Session whole(cm, {.threads = threads, .adapt_threads = false, .reuse_text = false});
    int64_t expected = 0;
    for (size_t k = 0; k < steps.size(); ++k) {
      const auto& [imu, lb, reused] = steps[k];
      const WindowOutputs& a = reuse.run(imu, lb);
      expected += reused;
      EXPECT_EQ(reuse.text_reuses(), expected) << "step " << k << ", " << threads << " threads";
      const WindowOutputs& b = whole.run(imu, lb);
      EXPECT_EQ(a.head_out, b.head_out) << "step " << k << ", " << threads << " threads";
      EXPECT_EQ(a.sigma, b.sigma) << "step " << k;
      EXPECT_EQ(a.rotmat, b.rotmat) << "step " << k;
      EXPECT_EQ(a.sim, b.sim) << "step " << k;
    }
    EXPECT_EQ(whole.text_reuses(), 0);
    g_allocs = 0;
    g_counting = true;
    for (int r = 0; r < 20; ++r) reuse.run(l.in.imu.data(), r % 3 ? &bank : &moved);
    g_counting = false;
    EXPECT_NO_ALLOCS() << threads << " threads, text reused and recomputed";
  }
  SKIP_IF_NOT_COUNTED();
}

// SPEC §3 is per frame and every kernel of it is row-invariant: the sensor encoder run on
// any chunk of a window's frames (1 frame up to all T, chunks that start anywhere) gives
// the rows of sensor.out and σ that Session::run computes for those frames, bit for bit;
// and run_encoded on the window's rows gives run()'s outputs. 1 and 2 threads, float32
// and bf16 (when this machine has a bf16 GEMM).
TEST(Session, EncodeFramesGivesTheWindowsRowsForAnyChunk) {
  int checked = 0;
  for (const char* stem : {"tiny_online_stress", "base_online_stress"}) {
    if (!have(stem)) continue;
    const Loaded l = load(stem);
    const Config& cfg = l.model.config;
    const int T = cfg.frames, C = cfg.dim, F = cfg.sigma_floats();
    for (Precision prec : {Precision::kF32, Precision::kBf16}) {
      std::shared_ptr<const CompiledModel> cm;
      try {
        cm = CompiledModel::compile(l.model, best_isa(), prec);
      } catch (const std::invalid_argument&) {
        continue;  // no bf16 GEMM on this machine
      }
      for (int threads : {1, 2}) {
        SCOPED_TRACE(std::string(stem) + " " + precision_name(prec) + ", " + std::to_string(threads) + " threads");
        Session s(cm, {.threads = threads});
        std::vector<float> sensor_out;
        s.set_trace([&](const std::string& name, const float* d, std::vector<int64_t> shape) {
          if (name == "sensor.out") sensor_out.assign(d, d + shape[0] * shape[1]);
        });
        const WindowOutputs want = s.run(l.in.imu.data());
        s.set_trace({});
        ASSERT_EQ(sensor_out.size(), static_cast<size_t>(T) * C);
        std::vector<float> out(sensor_out.size()), sigma(want.sigma.size());
        for (int chunk : {1, 2, 3, 4, 5, 7, 10, 13, 16, 29, T}) {
          std::fill(out.begin(), out.end(), 0.f), std::fill(sigma.begin(), sigma.end(), 0.f);
          for (int t0 = 0; t0 < T; t0 += chunk) {
            const int n = std::min(chunk, T - t0);
            const Session::SensorRows r = s.encode_frames(l.in.imu.data() + static_cast<size_t>(t0) * 72, n);
            std::copy_n(r.out, static_cast<size_t>(n) * C, out.data() + static_cast<size_t>(t0) * C);
            std::copy_n(r.sigma, static_cast<size_t>(n) * F, sigma.data() + static_cast<size_t>(t0) * F);
          }
          EXPECT_EQ(std::memcmp(out.data(), sensor_out.data(), out.size() * sizeof(float)), 0)
              << "sensor.out, chunks of " << chunk << " frames";
          EXPECT_EQ(std::memcmp(sigma.data(), want.sigma.data(), sigma.size() * sizeof(float)), 0)
              << "sigma, chunks of " << chunk << " frames";
        }
        const Session::SensorRows w = s.window_rows();
        std::copy(out.begin(), out.end(), w.out);
        std::copy(sigma.begin(), sigma.end(), w.sigma);
        const WindowOutputs& got = s.run_encoded();
        EXPECT_EQ(got.head_out, want.head_out);
        EXPECT_EQ(got.rotmat, want.rotmat);
        EXPECT_EQ(got.sigma, want.sigma);
        ++checked;
      }
    }
  }
  if (checked == 0) GTEST_SKIP() << "no stress goldens";
}

TEST(Session, EncodeFramesRefusesBadInput) {
  if (!have("tiny_online_stress") || !have("tiny_offline_stress")) GTEST_SKIP() << "no tiny goldens";
  const Loaded on = load("tiny_online_stress");
  Session s(CompiledModel::compile(on.model), {.threads = 1});
  const int T = on.model.config.frames;
  EXPECT_TRUE(throws_with([&] { s.encode_frames(on.in.imu.data(), 0); }, {"encode_frames", "1 to", "got 0"}));
  EXPECT_TRUE(throws_with([&] { s.encode_frames(on.in.imu.data(), T + 1); }, {"encode_frames", "got"}));
  std::vector<float> bad(on.in.imu.begin(), on.in.imu.begin() + 3 * 72);
  bad[2 * 72 + 5 * 12 + 1] = std::nanf("");
  EXPECT_TRUE(throws_with([&] { s.encode_frames(bad.data(), 3); }, {"frame 2", "sensor 5", "NaN"}));
  const Loaded off = load("tiny_offline_stress");
  Session so(CompiledModel::compile(off.model), {.threads = 1});
  EXPECT_TRUE(throws_with([&] { so.encode_frames(off.in.imu.data(), 5); }, {"online models"}));
  EXPECT_TRUE(throws_with([&] { so.run_encoded(); }, {"online models"}));
}

// Stream: after construction, push/poll/finish allocate nothing (callback and poll mode).
TEST(Session, StreamPushAllocatesNothing) {
  if (!have("tiny_online_stress")) GTEST_SKIP() << "no tiny golden";
  const Loaded l = load("tiny_online_stress");
  const auto cm = CompiledModel::compile(l.model);
  std::vector<float> raw(72 * 600);
  for (int f = 0; f < 600; ++f)
    for (int s = 0; s < 6; ++s) {
      float* x = raw.data() + f * 72 + s * 12;
      const float a = 0.01f * f + s, c = std::cos(a), sn = std::sin(a);
      x[0] = std::sin(0.1f * f), x[1] = 0.2f * s, x[2] = -0.1f;
      const float R[9] = {c, -sn, 0, sn, c, 0, 0, 0, 1};
      std::copy_n(R, 9, x + 3);
    }
  for (int threads : {1, 2})
    for (bool poll : {false, true}) {
      double sum = 0;
      int64_t got = 0;
      StreamOptions opt{.threads = threads};
      if (!poll)
        opt.on_pose = [&](const StreamPose& p) {
          sum += p.head_out[0];
          ++got;
        };
      Stream st(cm, opt);
      StreamPose p;
      for (int f = 0; f < 100; ++f) {  // warm-up (OpenMP pool)
        st.push(raw.data() + f * 72);
        while (poll && st.poll(p)) ++got;
      }
      g_allocs = 0;
      g_counting = true;
      for (int f = 100; f < 600; ++f) {
        st.push(raw.data() + f * 72);
        while (poll && st.poll(p)) sum += p.head_out[0], ++got;
      }
      st.finish();
      while (poll && st.poll(p)) sum += p.head_out[0], ++got;
      g_counting = false;
      EXPECT_NO_ALLOCS() << threads << " threads, " << (poll ? "poll" : "callback");
      EXPECT_EQ(got, 600);
      EXPECT_TRUE(std::isfinite(sum));
    }
  SKIP_IF_NOT_COUNTED();
}

// The counter is only as good as what it sees: every allocator form a library or the
// standard library may call must reach it.
void escape(void* p) { asm volatile("" : : "g"(p) : "memory"); }
TEST(Session, AllocationCounterSeesEveryAllocator) {
  SKIP_IF_NOT_COUNTED();
  struct Form {
    const char* name;
    void (*run)();
  };
  static void* (*volatile c_calloc)(size_t, size_t) = &std::calloc;
  static void* (*volatile c_realloc)(void*, size_t) = &std::realloc;
  static void* (*volatile c_aligned_alloc)(size_t, size_t) = &std::aligned_alloc;
  static int (*volatile c_posix_memalign)(void**, size_t, size_t) = &posix_memalign;
  static void* (*volatile c_memalign)(size_t, size_t) = &memalign;
  static void* (*volatile c_valloc)(size_t) = &valloc;
  static void* (*volatile c_malloc)(size_t) = &std::malloc;
  const std::align_val_t al{128};
  (void)al;
  const Form forms[] = {
      {"malloc",
       [] {
         void* p = c_malloc(24);
         escape(p);
         std::free(p);
       }},
      {"calloc",
       [] {
         void* p = c_calloc(3, 8);
         escape(p);
         std::free(p);
       }},
      {"realloc(nullptr)",
       [] {
         void* p = c_realloc(nullptr, 24);
         escape(p);
         std::free(p);
       }},
      {"aligned_alloc",
       [] {
         void* p = c_aligned_alloc(64, 128);
         escape(p);
         std::free(p);
       }},
      {"posix_memalign",
       [] {
         void* p = nullptr;
         if (c_posix_memalign(&p, 64, 128) == 0) escape(p);
         std::free(p);
       }},
      {"memalign",
       [] {
         void* p = c_memalign(64, 128);
         escape(p);
         std::free(p);
       }},
      {"valloc",
       [] {
         void* p = c_valloc(128);
         escape(p);
         std::free(p);
       }},
      {"operator new",
       [] {
         void* p = ::operator new(24);
         escape(p);
         ::operator delete(p);
       }},
      {"operator new[]",
       [] {
         void* p = ::operator new[](24);
         escape(p);
         ::operator delete[](p);
       }},
      {"operator new(nothrow)",
       [] {
         void* p = ::operator new(24, std::nothrow);
         escape(p);
         ::operator delete(p);
       }},
      {"operator new[](nothrow)",
       [] {
         void* p = ::operator new[](24, std::nothrow);
         escape(p);
         ::operator delete[](p);
       }},
      {"operator new(align)",
       [] {
         void* p = ::operator new (24, std::align_val_t{128});
         escape(p);
         ::operator delete (p, std::align_val_t{128});
       }},
      {"operator new[](align)",
       [] {
         void* p = ::operator new[](24, std::align_val_t{128});
         escape(p);
         ::operator delete[](p, std::align_val_t{128});
       }},
      {"operator new(align, nothrow)",
       [] {
         void* p = ::operator new (24, std::align_val_t{128}, std::nothrow);
         escape(p);
         ::operator delete (p, std::align_val_t{128});
       }},
      {"operator new[](align, nothrow)",
       [] {
         void* p = ::operator new[](24, std::align_val_t{128}, std::nothrow);
         escape(p);
         ::operator delete[](p, std::align_val_t{128});
       }},
      {"new-expression over-aligned",
       [] {
         struct alignas(256) A {
           float x[64];
         };
         A* a = new A;
         escape(a);
         delete a;
       }},
      {"std::vector",
       [] {
         std::vector<float> v(100);
         escape(v.data());
       }},
  };
  for (const Form& f : forms) {
    g_allocs = 0;
    g_counting = true;
    f.run();
    g_counting = false;
    EXPECT_GE(g_allocs.load(), 1) << f.name << " was not counted";
  }
  // realloc growing a live block counts too.
  void* p = c_malloc(8);
  escape(p);
  g_allocs = 0;
  g_counting = true;
  p = c_realloc(p, 1 << 20);
  g_counting = false;
  escape(p);
  std::free(p);
  EXPECT_GE(g_allocs.load(), 1) << "realloc(p, larger) was not counted";
}

// The golden comparison fails when it compares nothing, or less than the golden
// holds: a "golden" without the outputs (the model file itself), and one holding
// only sigma.
TEST(Session, GoldenComparisonFailsWhenItComparesTooLittle) {
  if (!have("tiny_online_stress")) GTEST_SKIP() << "no tiny golden";
  const Loaded l = load("tiny_online_stress");
  Session s(CompiledModel::compile(l.model), {.threads = 1});
  const WindowOutputs o = s.run(l.in.imu.data());
  Loaded hollow{Model::load(kDir + "/tiny_online_stress.safetensors"),
                SafeTensors::open(kDir + "/tiny_online_stress.safetensors"), l.in};
  EXPECT_NONFATAL_FAILURE(expect_matches_golden(hollow, o), "compared 0 of");
  SafeTensorsWriter w;
  const auto& si = l.golden.info("sigma");
  w.add_f32("sigma", si.shape, l.golden.to_f32("sigma"));
  Loaded partial{Model::load(kDir + "/tiny_online_stress.safetensors"),
                 SafeTensors::from_bytes(w.bytes(), "sigma-only golden"), l.in};
  EXPECT_NONFATAL_FAILURE(expect_matches_golden(partial, o), "the golden lacks: head.out");
  EXPECT_EQ(expect_matches_golden(l, o), 6);  // the real golden: every output compared
}

TEST(Session, TwoSessionsOnTwoThreadsShareOneModel) {
  if (!have("tiny_online_stress")) GTEST_SKIP() << "no tiny golden";
  const Loaded l = load("tiny_online_stress");
  const auto cm = CompiledModel::compile(l.model);
  WindowOutputs ra, rb;
  std::thread ta([&] {
    Session s(cm, {.threads = 1});
    for (int i = 0; i < 50; ++i) ra = s.run(l.in.imu.data());
  });
  std::thread tb([&] {
    Session s(cm, {.threads = 1});
    for (int i = 0; i < 50; ++i) rb = s.run(l.in.imu.data());
  });
  ta.join();
  tb.join();
  expect_matches_golden(l, ra);
  expect_matches_golden(l, rb);
  EXPECT_EQ(ra.head_out, rb.head_out);
}

// Profiling: every Linear of the SPEC graph is counted once per window under its
// shape, and the per-shape times add up to the GEMM total. Expected count from the
// config: σ (2) + the embedding (one per sensor) + sensor blocks (4 each) + HTT blocks
// (4 each) + merges (stages − 1) + restore (1) + head (2).
TEST(Session, ProfileCountsEveryLinearByShape) {
  if (!have("tiny_online_stress")) GTEST_SKIP() << "no tiny golden";
  const Loaded l = load("tiny_online_stress");
  const Config& c = l.model.config;
  int blocks = 0;
  for (int d : c.depths) blocks += d;
  const long per_window = 2 + Config::kSensors + 4L * c.sensor_depth + 4L * blocks + (c.stages() - 1) + 1 + 2;
  for (int threads : {1, 2}) {
    Session s(CompiledModel::compile(l.model), {.threads = threads, .profile = true});
    constexpr int kRuns = 5;
    for (int i = 0; i < kRuns; ++i) s.run(l.in.imu.data());
    const SessionProfile& p = s.profile();
    EXPECT_EQ(p.windows, kRuns);
    long calls = 0;
    double ms = 0;
    for (const auto& g : p.gemms) {
      calls += g.calls;
      ms += g.ms;
      EXPECT_EQ(g.calls % kRuns, 0) << g.M << "x" << g.K << "->" << g.N;
      EXPECT_TRUE(g.N == 72 || g.N == c.head_out() || g.N % c.dim == 0 || g.N == c.unc_hidden ||
                  g.N % c.sensor_dim == 0)
          << g.N;
    }
    EXPECT_EQ(calls, per_window * kRuns) << threads << " threads";
    EXPECT_NEAR(ms, p.ms[static_cast<int>(OpKind::kGemm)], 1e-9 * ms + 1e-12) << threads << " threads";
  }
}

// Profiling an int8 plan times each Linear's activation quantization apart (quant_ms by
// op, inside op_ms): present on exactly the Linears that are int8 (every GEMM but the
// float32 sensor embedding), a part of each one's time, and the window's bits are the
// unprofiled session's on 1 and 2 threads (the quantizer and run_quantized split of the
// call changes no row). A float32 plan has none.
TEST(Session, ProfileTimesInt8QuantizationApartWithTheSameBits) {
  if (!have("tiny_online_stress")) GTEST_SKIP() << "no tiny golden";
  const Loaded l = load("tiny_online_stress");
  for (Precision prec : {Precision::kInt8, Precision::kF32}) {
    const auto cm = CompiledModel::compile(l.model, best_isa(), prec);
    for (int threads : {1, 2}) {
      Session plain(cm, {.threads = threads, .adapt_threads = false});
      Session prof(cm, {.threads = threads, .profile = true, .adapt_threads = false});
      for (int i = 0; i < 3; ++i) {
        const WindowOutputs a = plain.run(l.in.imu.data());
        const WindowOutputs b = prof.run(l.in.imu.data());
        EXPECT_EQ(a.head_out, b.head_out) << precision_name(prec) << ", " << threads << " threads";
        EXPECT_EQ(a.sigma, b.sigma) << precision_name(prec) << ", " << threads << " threads";
      }
      const SessionProfile& p = prof.profile();
      const plan::Plan& pl = cm->plan();
      ASSERT_EQ(p.quant_ms.size(), pl.ops.size());
      int timed = 0;
      for (size_t i = 0; i < pl.ops.size(); ++i) {
        const plan::Op& o = pl.ops[i];
        const bool int8 = o.kind == OpKind::kGemm && !o.trace_only && o.w.type == GemmType::kInt8;
        if (int8) {
          EXPECT_GT(p.quant_ms[i], 0.0) << o.label;
          EXPECT_LT(p.quant_ms[i], p.op_ms[i]) << o.label;
          ++timed;
        } else {
          EXPECT_EQ(p.quant_ms[i], 0.0) << o.label;
        }
      }
      if (prec == Precision::kInt8)
        EXPECT_GE(timed, 10) << threads << " threads";
      else
        EXPECT_EQ(timed, 0);
    }
  }
}

TEST(Session, RejectsBadLabels) {
  if (!have("tiny_offline_default")) GTEST_SKIP() << "no tiny golden";
  const Loaded l = load("tiny_offline_default");
  Session s(CompiledModel::compile(l.model), {.threads = 1});
  EXPECT_THROW(s.run(l.in.imu.data(), nullptr), Error);
  WindowLabels bad = bank_labels(l);
  bad.group[0] = 7;
  try {
    s.run(l.in.imu.data(), &bad);
    FAIL() << "group 7 accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("group 7"), std::string::npos) << e.what();
  }
}

// Labels as token ids: the session's CLIP tower runs inside run(), still allocation-free.
TEST(Session, TokenLabelsRunTowerWithoutAllocating) {
  if (!have("tiny_offline_stress")) GTEST_SKIP() << "no tiny golden";
  const Loaded l = load("tiny_offline_stress");
  for (int threads : {1, 2}) {
    Session s(CompiledModel::compile(l.model), {.threads = threads});
    expect_matches_golden(l, s.run(l.in.imu.data(), &l.in.labels));
    for (int i = 0; i < 10; ++i) s.run(l.in.imu.data(), &l.in.labels);
    g_allocs = 0;
    g_counting = true;
    for (int i = 0; i < 200; ++i) s.run(l.in.imu.data(), &l.in.labels);
    g_counting = false;
    EXPECT_NO_ALLOCS() << threads << " threads";
  }
  SKIP_IF_NOT_COUNTED();
}

}  // namespace
}  // namespace imutext
