// The C API's threading contract (include/imutext/imutext.h "Threads"): a session or stream
// is used by one thread at a time and not from inside its own on_pose callback; a call
// made meanwhile returns IMUTEXT_ERROR_BUSY and changes nothing. And the sequence
// call's caller buffers are checked against the capacities it is given.
#include <atomic>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "imutext/imutext.h"
#include "model/io/safetensors.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;

struct Sample {
  std::vector<float> raw;
  int64_t L = 0;
};
Sample sample() {
  const SafeTensors in = SafeTensors::open(kDir + "/sample_imu.safetensors");
  return {in.to_f32("imu_raw"), in.info("imu_raw").shape[0]};
}

// Frames [first, first + n) of the sample, normalised by the C API.
std::vector<float> normalized(const imutext_model* m, const Sample& s, int64_t first, int64_t n) {
  std::vector<float> imu(static_cast<size_t>(n) * 72);
  EXPECT_EQ(imutext_normalize(m, s.raw.data() + first * 72, n, imu.data()), IMUTEXT_OK) << imutext_last_error();
  return imu;
}

bool says_the_rule(const char* msg) {
  return std::string(msg).find("used by one thread at a time") != std::string::npos;
}

// What the callback does to its own stream, and what came back.
struct Reentry {
  imutext_stream* st = nullptr;
  const float* frame = nullptr;
  std::vector<int64_t> frames;      // delivered, in order
  std::vector<float> rot;           // their rotmat
  std::vector<imutext_status> got;  // the statuses of the re-entrant calls
  std::vector<std::string> messages;
  bool reenter = true;
};

void on_pose_reenters(const imutext_pose* p, void* user) {
  auto* r = static_cast<Reentry*>(user);
  r->frames.push_back(p->frame);
  r->rot.insert(r->rot.end(), p->rotmat, p->rotmat + 135);
  if (!r->reenter) return;
  const auto note = [&](imutext_status s) {
    r->got.push_back(s);
    r->messages.emplace_back(imutext_last_error());
  };
  note(imutext_stream_push(r->st, r->frame));
  note(imutext_stream_push_normalized(r->st, r->frame));
  note(imutext_stream_finish(r->st));
  imutext_pose pose;
  int got = 0;
  note(imutext_stream_poll(r->st, &pose, &got));
  note(imutext_stream_destroy(r->st));
}

// push, finish, poll and destroy from inside on_pose are refused, and the stream goes
// on exactly as one whose callback does nothing (same frames, same bits).
TEST(CApiThreads, OnPoseReentryIsRefusedAndChangesNothing) {
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_default.safetensors").c_str(), &m), IMUTEXT_OK);
  const Sample s = sample();
  Reentry with, without;
  without.reenter = false;
  for (Reentry* r : {&with, &without}) {
    r->frame = s.raw.data();
    imutext_stream_options opt{1, 0, on_pose_reenters, r};
    ASSERT_EQ(imutext_stream_create(m, &opt, &r->st), IMUTEXT_OK) << imutext_last_error();
    for (int64_t f = 0; f < s.L; ++f)
      ASSERT_EQ(imutext_stream_push(r->st, s.raw.data() + f * 72), IMUTEXT_OK) << imutext_last_error();
    ASSERT_EQ(imutext_stream_finish(r->st), IMUTEXT_OK) << imutext_last_error();
    EXPECT_EQ(imutext_stream_destroy(r->st), IMUTEXT_OK);
  }
  ASSERT_EQ(with.frames.size(), static_cast<size_t>(s.L));
  for (int64_t f = 0; f < s.L; ++f) ASSERT_EQ(with.frames[f], f);
  EXPECT_EQ(with.frames, without.frames);
  EXPECT_EQ(0, std::memcmp(with.rot.data(), without.rot.data(), with.rot.size() * sizeof(float)));
  ASSERT_EQ(with.got.size(), 5 * static_cast<size_t>(s.L));
  for (size_t i = 0; i < with.got.size(); ++i) {
    ASSERT_EQ(with.got[i], IMUTEXT_ERROR_BUSY) << i << ": " << with.messages[i];
    ASSERT_TRUE(says_the_rule(with.messages[i].c_str())) << with.messages[i];
  }
  EXPECT_NE(with.messages[0].find("imutext_stream_push"), std::string::npos) << with.messages[0];
  EXPECT_NE(with.messages[4].find("imutext_stream_destroy"), std::string::npos) << with.messages[4];
  imutext_model_free(m);
}

// A second thread's push while the first is inside a push (held in its callback) is
// refused at once; the first push completes and the stream is intact.
TEST(CApiThreads, SecondThreadOnOneStreamIsRefused) {
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_default.safetensors").c_str(), &m), IMUTEXT_OK);
  const Sample s = sample();
  struct Gate {
    std::atomic<int> stage{0};  // 1: a pose is in its callback; 2: the other thread has tried
    int64_t delivered = 0;
  } gate;
  imutext_stream_options opt{1, 0,
                             [](const imutext_pose*, void* u) {
                               auto* g = static_cast<Gate*>(u);
                               if (g->delivered++ == 0) {
                                 g->stage = 1;
                                 while (g->stage.load() != 2) std::this_thread::yield();
                               }
                             },
                             &gate};
  imutext_stream* st = nullptr;
  ASSERT_EQ(imutext_stream_create(m, &opt, &st), IMUTEXT_OK);
  imutext_status other = IMUTEXT_OK, other_destroy = IMUTEXT_OK;
  std::string other_msg;
  std::thread t([&] {
    while (gate.stage.load() != 1) std::this_thread::yield();
    other = imutext_stream_push(st, s.raw.data());
    other_msg = imutext_last_error();  // per thread
    other_destroy = imutext_stream_destroy(st);
    gate.stage = 2;
  });
  int64_t pushed = 0;
  for (; pushed < s.L; ++pushed) ASSERT_EQ(imutext_stream_push(st, s.raw.data() + pushed * 72), IMUTEXT_OK);
  ASSERT_EQ(imutext_stream_finish(st), IMUTEXT_OK) << imutext_last_error();
  t.join();
  EXPECT_EQ(other, IMUTEXT_ERROR_BUSY) << other_msg;
  EXPECT_TRUE(says_the_rule(other_msg.c_str())) << other_msg;
  EXPECT_EQ(other_destroy, IMUTEXT_ERROR_BUSY);
  EXPECT_EQ(gate.delivered, s.L);  // every frame once: the refused push inserted none
  EXPECT_EQ(imutext_stream_destroy(st), IMUTEXT_OK);
  imutext_model_free(m);
}

// Two threads on one session (threads = 1 and 2): every call either returns the
// single-thread result bit for bit or IMUTEXT_ERROR_BUSY; none hangs or is wrong.
TEST(CApiThreads, TwoThreadsOnOneSessionNeverGetAWrongWindow) {
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_default.safetensors").c_str(), &m), IMUTEXT_OK);
  const Sample s = sample();
  const std::vector<float> imu = normalized(m, s, 0, 80), imu2 = normalized(m, s, 100, 80);
  for (int threads : {1, 2}) {
    imutext_session* sess = nullptr;
    ASSERT_EQ(imutext_session_create(m, threads, &sess), IMUTEXT_OK);
    std::vector<float> want1(80 * 135), want2(80 * 135);
    imutext_window_out o1{nullptr, nullptr, want1.data(), 0}, o2{nullptr, nullptr, want2.data(), 0};
    ASSERT_EQ(imutext_session_run(sess, imu.data(), nullptr, &o1), IMUTEXT_OK);
    ASSERT_EQ(imutext_session_run(sess, imu2.data(), nullptr, &o2), IMUTEXT_OK);
    std::atomic<int> wrong{0}, ok{0}, busy{0}, other{0};
    const auto worker = [&](const std::vector<float>& in, const std::vector<float>& want) {
      std::vector<float> rot(80 * 135);
      for (int i = 0; i < 150; ++i) {
        imutext_window_out o{nullptr, nullptr, rot.data(), 0};
        const imutext_status st = imutext_session_run(sess, in.data(), nullptr, &o);
        if (st == IMUTEXT_OK)
          ++ok, wrong += std::memcmp(rot.data(), want.data(), rot.size() * sizeof(float)) != 0;
        else if (st == IMUTEXT_ERROR_BUSY)
          ++busy;
        else
          ++other;
      }
    };
    std::thread a(worker, std::cref(imu), std::cref(want1)), b(worker, std::cref(imu2), std::cref(want2));
    a.join(), b.join();
    EXPECT_EQ(wrong.load(), 0) << threads << " threads";
    EXPECT_EQ(other.load(), 0) << threads << " threads";
    EXPECT_EQ(ok + busy, 300);
    EXPECT_GT(ok.load(), 0);
    EXPECT_EQ(imutext_session_destroy(sess), IMUTEXT_OK);
  }
  imutext_model_free(m);
}

// run_sequence checks the capacities before it runs: short buffers are
// IMUTEXT_ERROR_BUFFER with the figures, and nothing is written.
TEST(CApiThreads, RunSequenceChecksCapacities) {
  imutext_model* m = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_default.safetensors").c_str(), &m), IMUTEXT_OK);
  const Sample s = sample();
  const std::vector<float> imu = normalized(m, s, 0, s.L);
  imutext_session* sess = nullptr;
  ASSERT_EQ(imutext_session_create(m, 1, &sess), IMUTEXT_OK);
  std::vector<float> head(80 * 138 + 1, -7.f);  // room for 80 frames (and a sentinel)
  imutext_sequence_out out{nullptr, head.data(), nullptr, nullptr, nullptr, nullptr, 0, 80, 0};
  EXPECT_EQ(imutext_session_run_sequence(sess, imu.data(), s.L, nullptr, 0, nullptr, nullptr, &out),
            IMUTEXT_ERROR_BUFFER);
  const std::string msg = imutext_last_error();
  EXPECT_NE(msg.find("capacity is 80 frames, the sequence has " + std::to_string(s.L)), std::string::npos) << msg;
  for (float v : head) ASSERT_EQ(v, -7.f);
  out.capacity = 0;  // an initialiser from before the field existed
  EXPECT_EQ(imutext_session_run_sequence(sess, imu.data(), s.L, nullptr, 0, nullptr, nullptr, &out),
            IMUTEXT_ERROR_BUFFER);
  std::vector<float> full(s.L * 138);
  out.head_out = full.data(), out.capacity = s.L;
  EXPECT_EQ(imutext_session_run_sequence(sess, imu.data(), s.L, nullptr, 0, nullptr, nullptr, &out), IMUTEXT_OK)
      << imutext_last_error();
  EXPECT_EQ(imutext_session_run_sequence(sess, imu.data(), s.L, nullptr, -1, nullptr, nullptr, &out),
            IMUTEXT_ERROR_ARGUMENT);
  EXPECT_NE(std::string(imutext_last_error()).find("n_labels is -1"), std::string::npos) << imutext_last_error();
  // A whole sequence past the documented cap is refused with the figures, before a byte
  // of it is read (so a short buffer stands in for 2^20 + 1 frames here).
  imutext_sequence_out none{nullptr, nullptr, nullptr, nullptr, nullptr, nullptr, 0, 0, 0};
  EXPECT_EQ(imutext_session_run_sequence(sess, imu.data(), (int64_t{1} << 20) + 1, nullptr, 0, nullptr, nullptr, &none),
            IMUTEXT_ERROR);
  const std::string cap = imutext_last_error();
  EXPECT_NE(cap.find("1048577 frames would hold about"), std::string::npos) << cap;
  EXPECT_NE(cap.find("at most 1048576 frames"), std::string::npos) << cap;
  imutext_session_destroy(sess);
  imutext_model_free(m);

  // sim of an offline model: one float per window.
  if (!std::filesystem::exists(kDir + "/tiny_offline_stress.safetensors")) return;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_offline_stress.safetensors").c_str(), &m), IMUTEXT_OK);
  ASSERT_EQ(imutext_session_create(m, 1, &sess), IMUTEXT_OK);
  int64_t windows = 0;
  ASSERT_EQ(imutext_sequence_windows(m, s.L, &windows), IMUTEXT_OK);
  ASSERT_GT(windows, 1);
  std::vector<float> sim(windows, -7.f);
  imutext_sequence_out so{nullptr, nullptr, nullptr, nullptr, nullptr, sim.data(), 0, s.L, windows - 1};
  EXPECT_EQ(imutext_session_run_sequence(sess, imu.data(), s.L, nullptr, 0, nullptr, nullptr, &so),
            IMUTEXT_ERROR_BUFFER);
  EXPECT_NE(std::string(imutext_last_error()).find("sim_capacity is " + std::to_string(windows - 1)), std::string::npos)
      << imutext_last_error();
  for (float v : sim) ASSERT_EQ(v, -7.f);
  imutext_session_destroy(sess);
  imutext_model_free(m);
}

}  // namespace
}  // namespace imutext
