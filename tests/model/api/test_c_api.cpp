// The C API (include/imutext/imutext.h): statuses and messages, a window against a golden, the
// stream in poll mode against the stream reference.
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "imutext/imutext.h"
#include "model/drivers/golden.h"
#include "model/drivers/stream.h"
#include "model/io/safetensors.h"
#include "tests/support/test_util.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;

TEST(CApi, ErrorsAreStatusesWithMessages) {
  imutext_model* m = nullptr;
  EXPECT_EQ(imutext_model_load("/nonexistent.safetensors", &m), IMUTEXT_ERROR);
  EXPECT_EQ(m, nullptr);
  EXPECT_NE(std::string(imutext_last_error()).find("/nonexistent.safetensors"), std::string::npos);
  EXPECT_EQ(imutext_model_load("", &m), IMUTEXT_ERROR);  // said ": cannot open"
  EXPECT_EQ(std::string(imutext_last_error()).rfind("(empty path): cannot open", 0), 0u) << imutext_last_error();
  EXPECT_EQ(imutext_model_load(nullptr, &m), IMUTEXT_ERROR_ARGUMENT);
  EXPECT_EQ(imutext_stream_push(nullptr, nullptr), IMUTEXT_ERROR_ARGUMENT);
  EXPECT_EQ(imutext_model_free(nullptr), IMUTEXT_OK);
  imutext_session* s = nullptr;
  EXPECT_EQ(imutext_session_create(nullptr, 2, &s), IMUTEXT_ERROR_ARGUMENT);
  EXPECT_EQ(std::string(imutext_last_error()), "imutext_session_create: model is NULL");
  EXPECT_EQ(imutext_session_create_ex(nullptr, nullptr, &s), IMUTEXT_ERROR_ARGUMENT);
  EXPECT_EQ(std::string(imutext_last_error()), "imutext_session_create_ex: model is NULL");
  int64_t shape[8];
  int nd = 0;
  EXPECT_EQ(imutext_read_f32((kDir + "/sample_imu.safetensors").c_str(), "nope", nullptr, 0, shape, &nd),
            IMUTEXT_ERROR);
  float small[4];
  EXPECT_EQ(imutext_read_f32((kDir + "/sample_imu.safetensors").c_str(), "imu_raw", small, 4, shape, &nd),
            IMUTEXT_ERROR_BUFFER);
  EXPECT_EQ(nd, 3);
}

TEST(CApi, WindowMatchesGolden) {
  if (!std::filesystem::exists(kDir + "/tiny_online_stress.golden.safetensors")) GTEST_SKIP();
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_stress.safetensors").c_str(), &m), IMUTEXT_OK)
      << imutext_last_error();
  imutext_session* s = nullptr;
  ASSERT_EQ(imutext_session_create(m, 2, &s), IMUTEXT_OK);
  imutext_model_free(m);
  const SafeTensors g = SafeTensors::open(kDir + "/tiny_online_stress.golden.safetensors");
  const auto imu = g.to_f32("imu");
  std::vector<float> head(80 * 138), rot(80 * 135);
  imutext_window_out out{nullptr, head.data(), rot.data(), 0};
  ASSERT_EQ(imutext_session_run(s, imu.data(), nullptr, &out), IMUTEXT_OK) << imutext_last_error();
  // Every output the C API hands back, against the golden.
  const auto ref = g.to_f32("head.out");
  EXPECT_TRUE(compare_tensor("head.out", {80, 138}, head.data(), ref.data(), 80 * 138).ok);
  const auto ref_rot = g.to_f32("rotmat");
  EXPECT_TRUE(compare_tensor("rotmat", {80, 15, 3, 3}, rot.data(), ref_rot.data(), 80 * 135).ok);
  std::vector<float> sigma(80 * 72);
  imutext_window_out only_sigma{sigma.data(), nullptr, nullptr, 0};
  ASSERT_EQ(imutext_session_run(s, imu.data(), nullptr, &only_sigma), IMUTEXT_OK) << imutext_last_error();
  const auto ref_sigma = g.to_f32("sigma");
  EXPECT_TRUE(compare_tensor("sigma", {80, 72}, sigma.data(), ref_sigma.data(), 80 * 72).ok);
  // imutext_normalize: the golden's raw window to its normalised one.
  const auto raw = g.to_f32("imu_raw");
  imutext_model* m2 = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_stress.safetensors").c_str(), &m2), IMUTEXT_OK);
  std::vector<float> norm(raw.size(), -1.f);
  ASSERT_EQ(imutext_normalize(m2, raw.data(), 80, norm.data()), IMUTEXT_OK) << imutext_last_error();
  const auto dn = compare_tensor("imu", {80, 6, 12}, norm.data(), imu.data(), static_cast<int64_t>(imu.size()));
  EXPECT_TRUE(dn.ok) << "imutext_normalize vs the golden's imu: rel_err " << dn.rel_err;
  EXPECT_EQ(imutext_normalize(m2, nullptr, 80, norm.data()), IMUTEXT_ERROR_ARGUMENT);
  imutext_model_free(m2);
  auto bad = imu;
  bad[5 * 72 + 1 * 12 + 3] = NAN;
  EXPECT_EQ(imutext_session_run(s, bad.data(), nullptr, &out), IMUTEXT_ERROR);
  EXPECT_NE(std::string(imutext_last_error()).find("frame 5, sensor 1"), std::string::npos) << imutext_last_error();
  imutext_session_destroy(s);
}

// An offline model through the C API with token labels: every output (sigma,
// head_out, rotmat, sim) against the golden.
TEST(CApi, OfflineWindowWithLabelsMatchesGolden) {
  if (!std::filesystem::exists(kDir + "/tiny_offline_stress.golden.safetensors")) GTEST_SKIP();
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_offline_stress.safetensors").c_str(), &m), IMUTEXT_OK)
      << imutext_last_error();
  imutext_model_info info{};
  ASSERT_EQ(imutext_model_info_get(m, &info), IMUTEXT_OK);
  EXPECT_EQ(info.offline, 1);
  imutext_session* s = nullptr;
  ASSERT_EQ(imutext_session_create(m, 2, &s), IMUTEXT_OK) << imutext_last_error();
  const SafeTensors g = SafeTensors::open(kDir + "/tiny_offline_stress.golden.safetensors");
  const auto imu = g.to_f32("imu");
  const auto tokens = g.to_i32("label_tokens");
  const auto group = g.to_i32("label_group");
  const auto time = g.to_f32("label_time");
  const int n = static_cast<int>(group.size());
  ASSERT_EQ(tokens.size(), static_cast<size_t>(n) * info.label_context);
  imutext_labels labels{n, nullptr, tokens.data(), group.data(), time.data()};
  std::vector<float> sigma(80 * 72), head(80 * 138), rot(80 * 135);
  imutext_window_out out{sigma.data(), head.data(), rot.data(), NAN};
  ASSERT_EQ(imutext_session_run(s, imu.data(), &labels, &out), IMUTEXT_OK) << imutext_last_error();
  for (const auto& [name, buf, shape] : {std::tuple{"sigma", &sigma, std::vector<int64_t>{80, 72}},
                                         std::tuple{"head.out", &head, std::vector<int64_t>{80, 138}},
                                         std::tuple{"rotmat", &rot, std::vector<int64_t>{80, 15, 3, 3}}}) {
    const auto ref = g.to_f32(name);
    ASSERT_EQ(ref.size(), buf->size()) << name;
    const auto d = compare_tensor(name, shape, buf->data(), ref.data(), static_cast<int64_t>(ref.size()));
    EXPECT_TRUE(d.ok) << name << ": rel_err " << d.rel_err;
  }
  const auto sim = g.to_f32("sim");
  ASSERT_EQ(sim.size(), 1u);
  const auto ds = compare_tensor("sim", {}, &out.sim, sim.data(), 1);
  EXPECT_TRUE(ds.ok) << "sim " << out.sim << " vs " << sim[0];
  imutext_session_destroy(s);
  imutext_model_free(m);
}

// imutext_session_options: no spinning, no adapting, no text reuse give the default
// session's bits (window after window with the same labels: the reuse path against
// encoding each time); no tower refuses token labels and takes CLIP features; fields
// out of range are argument errors naming the field; the stream's options likewise.
TEST(CApi, SessionOptionsGiveTheSameBits) {
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_offline_stress.safetensors").c_str(), &m), IMUTEXT_OK)
      << imutext_last_error();
  const imutext_session_options d = imutext_session_options_default();
  EXPECT_EQ(d.threads, 2);
  EXPECT_EQ(d.spin_us, 100);
  EXPECT_EQ(d.adapt_threads + d.clip_tower + d.reuse_text, 3);
  imutext_session_options quiet = d;
  quiet.spin_us = 0, quiet.adapt_threads = 0, quiet.reuse_text = 0;
  imutext_session *a = nullptr, *b = nullptr, *c = nullptr;
  ASSERT_EQ(imutext_session_create_ex(m, nullptr, &a), IMUTEXT_OK) << imutext_last_error();
  ASSERT_EQ(imutext_session_create_ex(m, &quiet, &b), IMUTEXT_OK) << imutext_last_error();
  const SafeTensors g = SafeTensors::open(kDir + "/tiny_offline_stress.golden.safetensors");
  const auto imu = g.to_f32("imu");
  const auto tokens = g.to_i32("label_tokens");
  const auto group = g.to_i32("label_group");
  const auto time = g.to_f32("label_time");
  const auto clip = g.to_f32("text.clip.out");
  const int n = static_cast<int>(group.size());
  const imutext_labels by_tokens{n, nullptr, tokens.data(), group.data(), time.data()};
  const imutext_labels by_clip{n, clip.data(), nullptr, group.data(), time.data()};
  std::vector<float> ha(80 * 138), hb(80 * 138);
  for (int w = 0; w < 3; ++w) {
    imutext_window_out oa{nullptr, ha.data(), nullptr, NAN}, ob{nullptr, hb.data(), nullptr, NAN};
    ASSERT_EQ(imutext_session_run(a, imu.data(), &by_tokens, &oa), IMUTEXT_OK) << imutext_last_error();
    ASSERT_EQ(imutext_session_run(b, imu.data(), &by_tokens, &ob), IMUTEXT_OK) << imutext_last_error();
    EXPECT_EQ(std::memcmp(ha.data(), hb.data(), ha.size() * 4), 0) << "window " << w;
    EXPECT_EQ(std::bit_cast<uint32_t>(oa.sim), std::bit_cast<uint32_t>(ob.sim)) << "window " << w;
  }
  imutext_session_options towerless = d;
  towerless.clip_tower = 0;
  ASSERT_EQ(imutext_session_create_ex(m, &towerless, &c), IMUTEXT_OK) << imutext_last_error();
  imutext_window_out oc{nullptr, hb.data(), nullptr, NAN};
  EXPECT_EQ(imutext_session_run(c, imu.data(), &by_tokens, &oc), IMUTEXT_ERROR);
  EXPECT_NE(std::string(imutext_last_error()).find("without its CLIP tower"), std::string::npos)
      << imutext_last_error();
  ASSERT_EQ(imutext_session_run(c, imu.data(), &by_clip, &oc), IMUTEXT_OK) << imutext_last_error();
  imutext_window_out oa{nullptr, ha.data(), nullptr, NAN};
  ASSERT_EQ(imutext_session_run(a, imu.data(), &by_clip, &oa), IMUTEXT_OK) << imutext_last_error();
  EXPECT_EQ(std::memcmp(ha.data(), hb.data(), ha.size() * 4), 0);
  using Edit = void (*)(imutext_session_options&);
  const std::pair<const char*, Edit> edits[] = {{"threads", [](imutext_session_options& o) { o.threads = 0; }},
                                                {"spin_us", [](imutext_session_options& o) { o.spin_us = -1; }},
                                                {"reuse_text", [](imutext_session_options& o) { o.reuse_text = 2; }}};
  for (const auto& [field, bad] : edits) {
    imutext_session_options o = d;
    bad(o);
    imutext_session* s = reinterpret_cast<imutext_session*>(1);
    EXPECT_EQ(imutext_session_create_ex(m, &o, &s), IMUTEXT_ERROR_ARGUMENT) << field;
    EXPECT_EQ(s, nullptr) << field;
    EXPECT_NE(std::string(imutext_last_error()).find(field), std::string::npos) << imutext_last_error();
  }
  for (imutext_session* s : {a, b, c}) imutext_session_destroy(s);
  imutext_model_free(m);
  // A stream of two threads that never spin: the one-thread default stream's poses.
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_default.safetensors").c_str(), &m), IMUTEXT_OK);
  const auto raw = SafeTensors::open(kDir + "/sample_imu.safetensors").to_f32("imu_raw");
  std::vector<float> rot[2];
  for (int v = 0; v < 2; ++v) {
    const imutext_stream_options opt{v ? 2 : 1, 0, nullptr, nullptr};
    imutext_stream* st = nullptr;
    ASSERT_EQ(imutext_stream_create_ex(m, &opt, v ? &quiet : nullptr, &st), IMUTEXT_OK) << imutext_last_error();
    imutext_pose p;
    int got = 0;
    for (size_t f = 0; f < 120; ++f) {
      ASSERT_EQ(imutext_stream_push(st, raw.data() + f * 72), IMUTEXT_OK) << imutext_last_error();
      while (imutext_stream_poll(st, &p, &got) == IMUTEXT_OK && got)
        rot[v].insert(rot[v].end(), p.rotmat, p.rotmat + 135);
    }
    imutext_stream_destroy(st);
  }
  ASSERT_FALSE(rot[0].empty());
  EXPECT_EQ(rot[0], rot[1]);
  imutext_session_options bad = d;
  bad.spin_us = 2000000;
  const imutext_stream_options opt{1, 0, nullptr, nullptr};
  imutext_stream* st = nullptr;
  EXPECT_EQ(imutext_stream_create_ex(m, &opt, &bad, &st), IMUTEXT_ERROR_ARGUMENT);
  EXPECT_NE(std::string(imutext_last_error()).find("spin_us"), std::string::npos) << imutext_last_error();
  imutext_model_free(m);
}

TEST(CApi, StreamPollMatchesReference) {
  if (!std::filesystem::exists(kDir + "/sample_imu.ref.tiny_online_default.safetensors")) GTEST_SKIP();
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_default.safetensors").c_str(), &m), IMUTEXT_OK);
  imutext_stream_options opt{1, 0, nullptr, nullptr};
  imutext_stream* st = nullptr;
  ASSERT_EQ(imutext_stream_create(m, &opt, &st), IMUTEXT_OK) << imutext_last_error();
  const SafeTensors in = SafeTensors::open(kDir + "/sample_imu.safetensors");
  const auto raw = in.to_f32("imu_raw");
  const int64_t L = in.info("imu_raw").shape[0];
  std::vector<float> rot(L * 135);
  int64_t next = 0;
  imutext_pose p;
  int got = 0;
  const auto drain = [&] {
    while (imutext_stream_poll(st, &p, &got) == IMUTEXT_OK && got) {
      ASSERT_EQ(p.frame, next);
      std::copy_n(p.rotmat, 135, rot.data() + next * 135);
      ++next;
    }
  };
  for (int64_t f = 0; f < L; ++f) {
    ASSERT_EQ(imutext_stream_push(st, raw.data() + f * 72), IMUTEXT_OK) << imutext_last_error();
    drain();
  }
  ASSERT_EQ(imutext_stream_finish(st), IMUTEXT_OK) << imutext_last_error();
  drain();
  EXPECT_EQ(next, L);
  const auto ref = rotmat_of_rot6d(
      SafeTensors::open(kDir + "/sample_imu.ref.tiny_online_default.safetensors").to_f32("rot6d"), L, 90, 15);
  EXPECT_TRUE(compare_tensor("rotmat", {}, rot.data(), ref.data(), L * 135).ok);
  EXPECT_EQ(imutext_stream_finish(st), IMUTEXT_ERROR);
  imutext_stream_destroy(st);
  // Queue full is its own status.
  opt.queue_capacity = 5;
  ASSERT_EQ(imutext_stream_create(m, &opt, &st), IMUTEXT_OK);
  imutext_status s = IMUTEXT_OK;
  for (int64_t f = 0; f < L && s == IMUTEXT_OK; ++f) s = imutext_stream_push(st, raw.data() + f * 72);
  EXPECT_EQ(s, IMUTEXT_ERROR_QUEUE_FULL) << imutext_last_error();
  imutext_stream_destroy(st);
  imutext_model_free(m);
}

// tools/stream_example.c (the C API in callback mode, as a device loop runs it)
// writes every pose; they equal the C++ Stream's on the same input, bit for bit
// (both one thread), frame for frame.
TEST(CApi, StreamExampleMatchesCppStream) {
  const std::string w = kDir + "/tiny_online_default.safetensors", in = kDir + "/sample_imu.safetensors";
  if (!std::filesystem::exists(w)) GTEST_SKIP();
  const std::string poses = (std::filesystem::temp_directory_path() / "imutext_c_stream_poses.f32").string();
  std::filesystem::remove(poses);
  const CliResult r = run_cli(IMUTEXT_STREAM_EXAMPLE, w + " " + in + " 50 " + poses);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("frames in 317, out 317, in order"), std::string::npos) << r.out;
  std::ifstream g(poses, std::ios::binary | std::ios::ate);
  const auto bytes = static_cast<size_t>(g.tellg());
  g.seekg(0);
  std::vector<float> got(bytes / sizeof(float));
  g.read(reinterpret_cast<char*>(got.data()), static_cast<std::streamsize>(bytes));
  constexpr size_t kPose = 138 + 135 + 72;
  const SafeTensors src = SafeTensors::open(in);
  const auto raw = src.to_f32("imu_raw");
  const int64_t L = src.info("imu_raw").shape[0];
  ASSERT_EQ(got.size(), static_cast<size_t>(L) * kPose);

  const auto model = std::make_shared<const Model>(Model::load(w));
  std::vector<float> want;
  int64_t next = 0;
  StreamOptions opt;
  opt.threads = 1;
  opt.on_pose = [&](const StreamPose& p) {
    EXPECT_EQ(p.frame, next++);
    want.insert(want.end(), p.head_out, p.head_out + 138);
    want.insert(want.end(), p.rotmat, p.rotmat + 135);
    want.insert(want.end(), p.sigma, p.sigma + 72);
  };
  Stream st(CompiledModel::compile(model), opt);
  for (int64_t i = 0; i < L; ++i) st.push(raw.data() + i * 72);
  st.finish();
  ASSERT_EQ(want.size(), got.size());
  size_t differ = 0, first = got.size();
  for (size_t i = 0; i < got.size(); ++i)
    if (std::bit_cast<uint32_t>(got[i]) != std::bit_cast<uint32_t>(want[i]) && differ++ == 0) first = i;
  EXPECT_EQ(differ, 0u) << "first at frame " << first / kPose << ", float " << first % kPose << ": C " << got[first]
                        << ", C++ " << want[first];
}

// The offline sequence driver through the C API against the PyTorch reference driver's
// export (token labels, 3 windows), smoothing against the export's smoothed output, and
// the online model's sequence against the reference stream.
TEST(CApi, SequencesAgainstTheReferenceDrivers) {
  const std::string ref_path = kDir + "/sequence.ref.tiny_offline_stress.safetensors";
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_offline_stress.safetensors").c_str(), &m), IMUTEXT_OK)
      << imutext_last_error();
  imutext_model_info info;
  ASSERT_EQ(imutext_model_info_get(m, &info), IMUTEXT_OK);
  const SafeTensors ref = SafeTensors::open(ref_path);
  const auto raw = ref.to_f32("imu_raw");
  const int64_t L = ref.info("imu_raw").shape[0];
  std::vector<float> imu(raw.size());
  ASSERT_EQ(imutext_normalize(m, raw.data(), L, imu.data()), IMUTEXT_OK) << imutext_last_error();
  const auto tok = ref.to_i32("label_tokens");
  const auto grp = ref.to_i32("label_group");
  const auto span = ref.to_i32("label_span");
  std::vector<imutext_sequence_label> labels(grp.size());
  for (size_t i = 0; i < grp.size(); ++i)
    labels[i] = {nullptr, grp[i], span[2 * i], span[2 * i + 1], nullptr, tok.data() + i * info.label_context};
  int64_t windows = 0;
  ASSERT_EQ(imutext_sequence_windows(m, L, &windows), IMUTEXT_OK);
  EXPECT_EQ(windows, ref.info("sim").shape[0]);
  imutext_session* s = nullptr;
  ASSERT_EQ(imutext_session_create(m, 1, &s), IMUTEXT_OK);
  std::vector<float> head(L * 138), head_s(L * 138), rot_s(L * 135), sigma(L * 72), sim(windows, NAN);
  imutext_sequence_out out{sigma.data(), head.data(), nullptr, head_s.data(), rot_s.data(), sim.data(), 0, L, windows};
  ASSERT_EQ(imutext_session_run_sequence(s, imu.data(), L, labels.data(), static_cast<int>(labels.size()), nullptr,
                                         nullptr, &out),
            IMUTEXT_OK)
      << imutext_last_error();
  EXPECT_EQ(out.windows, windows);
  for (const auto& [name, got] : {std::pair<std::string, const std::vector<float>*>{"head.out", &head},
                                  {"head.out_smoothed", &head_s},
                                  {"sim", &sim}}) {
    const auto want = ref.to_f32(name);
    ASSERT_EQ(want.size(), got->size()) << name;
    const auto d =
        compare_tensor(name, ref.info(name).shape, got->data(), want.data(), static_cast<int64_t>(want.size()));
    EXPECT_TRUE(d.ok) << name << " rel_err " << d.rel_err;
  }
  // imutext_smooth on the reference's own head output gives its smoothed output.
  const auto ref_head = ref.to_f32("head.out"), ref_smooth = ref.to_f32("head.out_smoothed");
  std::vector<float> sm(ref_head.size()), sm_rot(L * 135);
  ASSERT_EQ(imutext_smooth(m, ref_head.data(), L, sm.data(), sm_rot.data()), IMUTEXT_OK) << imutext_last_error();
  EXPECT_TRUE(compare_tensor("head.out_smoothed", {L, 138}, sm.data(), ref_smooth.data(), L * 138).ok);
  EXPECT_EQ(imutext_smooth(m, ref_head.data(), 0, sm.data(), nullptr), IMUTEXT_ERROR_ARGUMENT);
  // Bad labels are named.
  labels[0].group = 3;
  EXPECT_EQ(imutext_session_run_sequence(s, imu.data(), L, labels.data(), 1, nullptr, nullptr, &out), IMUTEXT_ERROR);
  EXPECT_NE(std::string(imutext_last_error()).find("label 0: group must be 0 or 1"), std::string::npos);
  imutext_session_destroy(s);
  imutext_model_free(m);

  // Online: the C API sequence is SPEC §8 streaming, against the reference stream.
  const SafeTensors sref = SafeTensors::open(kDir + "/sample_imu.ref.tiny_online_default.safetensors");
  const SafeTensors sample = SafeTensors::open(kDir + "/sample_imu.safetensors");
  const auto sraw = sample.to_f32("imu_raw");
  const int64_t SL = sample.info("imu_raw").shape[0];
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_default.safetensors").c_str(), &m), IMUTEXT_OK);
  std::vector<float> simu(sraw.size()), srot(SL * 135), ssig(SL * 72);
  ASSERT_EQ(imutext_normalize(m, sraw.data(), SL, simu.data()), IMUTEXT_OK);
  ASSERT_EQ(imutext_session_create(m, 1, &s), IMUTEXT_OK);
  imutext_sequence_out so{ssig.data(), nullptr, srot.data(), nullptr, nullptr, nullptr, 0, SL, 0};
  ASSERT_EQ(imutext_session_run_sequence(s, simu.data(), SL, nullptr, 0, nullptr, nullptr, &so), IMUTEXT_OK)
      << imutext_last_error();
  const auto want_sig = sref.to_f32("sigma");
  EXPECT_TRUE(compare_tensor("sigma", {SL, 72}, ssig.data(), want_sig.data(), SL * 72).ok);
  // The same frames pushed normalised into a stream (poll mode) give the same poses.
  imutext_stream* st = nullptr;
  const imutext_stream_options sopt{1, 0, nullptr, nullptr};
  ASSERT_EQ(imutext_stream_create(m, &sopt, &st), IMUTEXT_OK);
  std::vector<float> polled;
  imutext_pose pose;
  int got = 0;
  const auto drain = [&] {
    while (imutext_stream_poll(st, &pose, &got) == IMUTEXT_OK && got)
      polled.insert(polled.end(), pose.rotmat, pose.rotmat + 135);
  };
  for (int64_t t = 0; t < SL; ++t) {
    ASSERT_EQ(imutext_stream_push_normalized(st, simu.data() + t * 72), IMUTEXT_OK) << imutext_last_error();
    drain();
  }
  ASSERT_EQ(imutext_stream_finish(st), IMUTEXT_OK);
  drain();
  EXPECT_EQ(polled, srot);
  imutext_stream_destroy(st);
  imutext_sequence_label one{"walk", 1, 0, 10, nullptr, nullptr};
  EXPECT_EQ(imutext_session_run_sequence(s, simu.data(), SL, &one, 1, nullptr, nullptr, &so), IMUTEXT_ERROR);
  EXPECT_NE(std::string(imutext_last_error()).find("online model takes no labels"), std::string::npos);
  imutext_session_destroy(s);
  imutext_model_free(m);
}

// Labels as text: a bank's rows, and (base offline model) the tokenizer + CLIP tower
// against the Python-built bank; the tokenizer against CLIP's known ids.
TEST(CApi, TokenizerBanksAndTextLabels) {
  const std::string vocab = std::string(IMUTEXT_SHARED_DIR) + "/data/clip/bpe_simple_vocab_16e6.txt.gz";
  imutext_tokenizer* tok = nullptr;
  ASSERT_EQ(imutext_tokenizer_load(vocab.c_str(), &tok), IMUTEXT_OK) << imutext_last_error();
  std::vector<int32_t> ids(77, -1);
  ASSERT_EQ(imutext_tokenize(tok, "sit down", 77, 0, ids.data()), IMUTEXT_OK);
  EXPECT_EQ(std::vector<int32_t>(ids.begin(), ids.begin() + 5), (std::vector<int32_t>{49406, 4037, 1136, 49407, 0}));
  EXPECT_EQ(imutext_tokenize(tok, "a b c d", 4, 0, ids.data()), IMUTEXT_ERROR);
  ASSERT_EQ(imutext_tokenize(tok, "a b c d", 4, 1, ids.data()), IMUTEXT_OK);
  EXPECT_EQ(ids[3], 49407);
  imutext_tokenizer* none = nullptr;
  EXPECT_EQ(imutext_tokenizer_load("/nonexistent.txt.gz", &none), IMUTEXT_ERROR);
  EXPECT_EQ(none, nullptr);

  // A bank for the tiny offline model, written here: its rows come back as they are.
  const Model tiny = Model::load(kDir + "/tiny_offline_stress.safetensors");
  const int w = tiny.config.text->width;
  std::vector<float> feats(2 * w);
  for (int i = 0; i < 2 * w; ++i) feats[i] = std::sin(0.37f * i);
  SafeTensorsWriter wr;
  wr.add_f32("bank.features", {2, w}, feats);
  wr.set_metadata("imutext.format", "1");
  wr.set_metadata("imutext.bank_labels", R"(["walk","sit"])");
  wr.set_metadata("imutext.clip_digest", tiny.clip_digest);
  const std::string bank_path = (std::filesystem::temp_directory_path() / "imutext_c_api.bank").string();
  wr.write(bank_path);
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_offline_stress.safetensors").c_str(), &m), IMUTEXT_OK);
  imutext_bank* bank = nullptr;
  ASSERT_EQ(imutext_bank_load(bank_path.c_str(), m, &bank), IMUTEXT_OK) << imutext_last_error();
  const char* texts[] = {"sit", "walk"};
  std::vector<float> got(2 * w);
  ASSERT_EQ(imutext_encode_labels(m, texts, 2, bank, nullptr, got.data()), IMUTEXT_OK) << imutext_last_error();
  EXPECT_EQ(std::vector<float>(got.begin(), got.begin() + w), std::vector<float>(feats.begin() + w, feats.end()));
  const char* unknown[] = {"dance"};
  EXPECT_EQ(imutext_encode_labels(m, unknown, 1, bank, nullptr, got.data()), IMUTEXT_ERROR);
  EXPECT_NE(std::string(imutext_last_error()).find("'dance'"), std::string::npos) << imutext_last_error();
  // A text label through the bank gives what the same feature given directly gives.
  const SafeTensors ref = SafeTensors::open(kDir + "/sequence.ref.tiny_offline_stress.safetensors");
  std::vector<float> imu(ref.to_f32("imu_raw").size());
  const int64_t L = ref.info("imu_raw").shape[0];
  ASSERT_EQ(imutext_normalize(m, ref.to_f32("imu_raw").data(), L, imu.data()), IMUTEXT_OK);
  imutext_session* s = nullptr;
  ASSERT_EQ(imutext_session_create(m, 1, &s), IMUTEXT_OK);
  std::vector<float> a(L * 138), b(L * 138);
  imutext_sequence_label by_text[2] = {{"walk", 1, 10, 90, nullptr, nullptr}, {"sit", 0, -1, -1, nullptr, nullptr}};
  imutext_sequence_label by_clip[2] = {{"walk", 1, 10, 90, feats.data(), nullptr},
                                       {"sit", 0, -1, -1, feats.data() + w, nullptr}};
  imutext_sequence_out oa{nullptr, a.data(), nullptr, nullptr, nullptr, nullptr, 0, L, 0}, ob = oa;
  ob.head_out = b.data();
  ASSERT_EQ(imutext_session_run_sequence(s, imu.data(), L, by_text, 2, bank, nullptr, &oa), IMUTEXT_OK)
      << imutext_last_error();
  ASSERT_EQ(imutext_session_run_sequence(s, imu.data(), L, by_clip, 2, nullptr, nullptr, &ob), IMUTEXT_OK);
  EXPECT_EQ(a, b);
  EXPECT_EQ(imutext_session_run_sequence(s, imu.data(), L, by_text, 2, nullptr, nullptr, &oa), IMUTEXT_ERROR);
  imutext_session_destroy(s);
  imutext_bank_free(bank);
  imutext_model_free(m);

  // The base offline model: tokenizer + CLIP tower against the bank the Python builder made.
  const std::string base = kDir + "/base_offline.safetensors", base_bank = kDir + "/base_offline.bank.safetensors";
  if (std::filesystem::exists(base) && std::filesystem::exists(base_bank)) {
    ASSERT_EQ(imutext_model_load(base.c_str(), &m), IMUTEXT_OK) << imutext_last_error();
    ASSERT_EQ(imutext_bank_load(base_bank.c_str(), m, &bank), IMUTEXT_OK) << imutext_last_error();
    const char* walk[] = {"walk", "turn left"};
    std::vector<float> from_bank(2 * 512), from_tower(2 * 512);
    ASSERT_EQ(imutext_encode_labels(m, walk, 2, bank, nullptr, from_bank.data()), IMUTEXT_OK) << imutext_last_error();
    ASSERT_EQ(imutext_encode_labels(m, walk, 2, nullptr, tok, from_tower.data()), IMUTEXT_OK) << imutext_last_error();
    EXPECT_TRUE(compare_tensor("clip", {2, 512}, from_tower.data(), from_bank.data(), 2 * 512).ok);
    imutext_bank_free(bank);
    imutext_model_free(m);
  }
  imutext_tokenizer_free(tok);
}

// Recordings and calibration: a CSV read back, and a hand-made T-pose: device-to-bone
// offsets R_SB[s] (rotations about z by 30°·s), acceleration offsets b[s], then a body
// frame Q, a that to_body must give back, step by step and as a whole recording.
TEST(CApi, RecordingsAndCalibration) {
  const std::string csv = (std::filesystem::temp_directory_path() / "imutext_c_api.csv").string();
  {
    std::ofstream f(csv);
    f << "frame,sensor,qw,qx,qy,qz,ax,ay,az\n";
    for (int t = 0; t < 2; ++t)
      for (int k = 0; k < 6; ++k) f << t << "," << k << ",1,0,0,0," << t << ",0,0\n";
  }
  int64_t frames = 0;
  ASSERT_EQ(imutext_read_recording_csv(csv.c_str(), nullptr, 0, &frames), IMUTEXT_OK) << imutext_last_error();
  EXPECT_EQ(frames, 2);
  std::vector<float> rec(frames * 72);
  EXPECT_EQ(imutext_read_recording_csv(csv.c_str(), rec.data(), 10, &frames), IMUTEXT_ERROR_BUFFER);
  ASSERT_EQ(imutext_read_recording_csv(csv.c_str(), rec.data(), rec.size(), &frames), IMUTEXT_OK);
  EXPECT_EQ(rec[72], 1.f);     // frame 1, sensor 0, ax
  EXPECT_EQ(rec[3 + 4], 1.f);  // R[1][1]

  const auto rz = [](double deg, float* R) {
    const double a = deg * M_PI / 180, c = std::cos(a), s = std::sin(a);
    const double m[9] = {c, -s, 0, s, c, 0, 0, 0, 1};
    for (int i = 0; i < 9; ++i) R[i] = static_cast<float>(m[i]);
  };
  const float Q[9] = {0, 0, 1, 0, 1, 0, -1, 0, 0}, a[3] = {0.5f, -1.f, 2.f};
  std::vector<float> raw(3 * 72);  // 2 T-pose frames, then the body frame (Q, a)
  for (int s = 0; s < 6; ++s) {
    float Rsb[9];
    rz(30.0 * s, Rsb);
    const float b[3] = {0.1f * s, -0.2f, 0.05f};
    for (int t = 0; t < 3; ++t) {
      float* x = raw.data() + t * 72 + s * 12;
      // R_IS = R_WB R_SBᵀ (world alignment identity), acceleration in the world: a + b.
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          double v = 0;
          for (int k = 0; k < 3; ++k) v += (t < 2 ? (i == k) : Q[i * 3 + k]) * Rsb[j * 3 + k];
          x[3 + i * 3 + j] = static_cast<float>(v);
        }
      for (int i = 0; i < 3; ++i) x[i] = (t < 2 ? 0.f : a[i]) + b[i];
    }
  }
  imutext_calibration* c = nullptr;
  ASSERT_EQ(imutext_calibration_create(IMUTEXT_ACC_MS2, IMUTEXT_ACC_GLOBAL, &c), IMUTEXT_OK);
  float body[72];
  EXPECT_EQ(imutext_calibration_to_body(c, raw.data() + 144, body), IMUTEXT_ERROR);  // not calibrated yet
  const float I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  ASSERT_EQ(imutext_calibration_align_world(c, I, I), IMUTEXT_OK);
  ASSERT_EQ(imutext_calibration_tpose(c, raw.data(), 2, nullptr), IMUTEXT_OK) << imutext_last_error();
  ASSERT_EQ(imutext_calibration_to_body(c, raw.data() + 144, body), IMUTEXT_OK) << imutext_last_error();
  for (int s = 0; s < 6; ++s) {
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(body[s * 12 + i], a[i], 1e-5) << s;
    for (int i = 0; i < 9; ++i) EXPECT_NEAR(body[s * 12 + 3 + i], Q[i], 1e-5) << s;
  }
  std::vector<float> whole(raw.size());
  ASSERT_EQ(imutext_calibrate_recording(raw.data(), 3, IMUTEXT_ACC_MS2, IMUTEXT_ACC_GLOBAL, 2, nullptr, whole.data()),
            IMUTEXT_OK);
  EXPECT_EQ(std::vector<float>(whole.begin() + 144, whole.end()), std::vector<float>(body, body + 72));
  // skip_tpose: the readings converted only (g → m/s²).
  imutext_calibration* g = nullptr;
  ASSERT_EQ(imutext_calibration_create(IMUTEXT_ACC_G, IMUTEXT_ACC_GLOBAL, &g), IMUTEXT_OK);
  ASSERT_EQ(imutext_calibration_align_world(g, I, I), IMUTEXT_OK);
  ASSERT_EQ(imutext_calibration_skip_tpose(g), IMUTEXT_OK);
  ASSERT_EQ(imutext_calibration_to_body(g, raw.data() + 144, body), IMUTEXT_OK);
  EXPECT_NEAR(body[0], (a[0] + 0.f) * 9.80665f, 1e-4);
  EXPECT_EQ(imutext_calibrate_recording(raw.data(), 3, IMUTEXT_ACC_MS2, IMUTEXT_ACC_GLOBAL, 4, nullptr, whole.data()),
            IMUTEXT_ERROR);
  // A vendor's world (SPEC §7): ENU with the subject facing north (90° from east) takes
  // north to W's forward +z, up (+z) to +y and west (the subject's left) to +x.
  float Rw[9];
  ASSERT_EQ(imutext_vendor_world("enu", 90, Rw), IMUTEXT_OK);
  const float want_w[9] = {-1, 0, 0, 0, 0, 1, 0, 1, 0};
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(Rw[i], want_w[i], 1e-7) << i;
  // NED facing east: 90° counterclockwise from north seen from above is west, so facing
  // east is −90°; east (+y) becomes +z, up (−z) +y, north (the left) +x.
  ASSERT_EQ(imutext_vendor_world("ned", -90, Rw), IMUTEXT_OK);
  const float want_ned[9] = {1, 0, 0, 0, 0, -1, 0, 1, 0};
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(Rw[i], want_ned[i], 1e-7) << i;
  EXPECT_EQ(imutext_vendor_world("xyz\n", 0, Rw), IMUTEXT_ERROR);
  EXPECT_NE(std::string(imutext_last_error()).find("world frame 'xyz\\x0a' is not one of w, enu, nwu, ned"),
            std::string::npos)
      << imutext_last_error();
  EXPECT_EQ(imutext_vendor_world("enu", std::nan(""), Rw), IMUTEXT_ERROR);
  // Any finite facing is a direction: 90° plus a million turns is 90°, 1e308 is accepted.
  ASSERT_EQ(imutext_vendor_world("enu", 90 + 360.0 * 1e6, Rw), IMUTEXT_OK);
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(Rw[i], want_w[i], 1e-7) << i;
  ASSERT_EQ(imutext_vendor_world("enu", 1e308, Rw), IMUTEXT_OK);
  for (int i = 0; i < 9; ++i) EXPECT_TRUE(std::isfinite(Rw[i])) << i;
  imutext_calibration* bad = nullptr;
  EXPECT_EQ(imutext_calibration_create(7, IMUTEXT_ACC_GLOBAL, &bad), IMUTEXT_ERROR);
  EXPECT_EQ(bad, nullptr);
  imutext_calibration_free(c);
  imutext_calibration_free(g);
  imutext_calibration_free(nullptr);
}

}  // namespace
}  // namespace imutext
