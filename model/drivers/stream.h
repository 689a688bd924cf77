#pragma once
// SPEC §8 online streaming, one frame at a time.
//
// StreamCore is the emission rule and nothing else, the ONE implementation of it in the
// library: it keeps the last T normalised frames in a ring, says when a window is due
// (n a multiple of stream_hop, with a real frame to emit), assembles the window [n−T, n)
// (indices below 0 repeat frame 0, padding after finish() repeats the last frame) and
// which window positions go to which frames. Stream (the device-facing class) and
// run_stream (model/drivers/sequence.h, over a recorded sequence, any window runner) are both
// built on it.
//
// Stream owns one Session on a shared CompiledModel, validates every raw reading at
// push, normalises it (SPEC §1) and delivers each real frame's pose exactly once, in
// order, through a callback or a fixed-capacity poll queue. Nothing allocates after
// construction. Every stream_hop frames a push runs the sensor encoder (SPEC §3, per
// frame) on the frames it has not seen, then the rest of the window on the T frames'
// cached rows: the same bits as Session::run on the window.
#include <algorithm>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "model/graph/session.h"
#include "model/io/frame.h"

namespace imutext {

// Thrown by Stream when the poll queue lacks room (the stream is unchanged: poll, retry).
class QueueFull : public Error {
 public:
  using Error::Error;
};

class StreamCore {
 public:
  explicit StreamCore(const Config& cfg);

  // Adds one normalised frame [6, 12]. True when a window is due: window() and the
  // emission range are then valid until the next call.
  bool push(const float* frame);
  // No more real frames. Then call pad() until it returns false; each true is a due
  // window (padded with the last frame). Calling finish() with no frame is an error.
  void finish();
  bool pad();
  // Whether the next push() will make a window due.
  bool would_run_next() const;
  bool finished() const { return finished_; }
  // Every real frame emitted (only after finish()).
  bool done() const { return finished_ && emitted_ == received_; }

  int64_t received() const { return received_; }  // real frames pushed
  int64_t emitted() const { return emitted_; }    // frames [0, emitted) delivered
  // Frames a pad() sequence still has to emit.
  int64_t pending() const { return received_ - emitted_; }

  // The due window [T, 6, 12], its first emitted frame and window position, and how many.
  const float* window() const { return window_.data(); }
  // The due window's frames: virtual frame window_start() + i at position i, a copy of
  // real frame frame_at(i) (frame 0 before the stream's start, the last frame after its end).
  int64_t window_start() const { return n_ - T_; }
  int64_t frame_at(int i) const { return std::clamp<int64_t>(n_ - T_ + i, 0, received_ - 1); }
  int64_t emit_frame() const { return emit_frame_; }
  int emit_pos() const { return emit_pos_; }
  int emit_count() const { return emit_count_; }
  // Marks the due window's frames delivered (call after using its outputs).
  void commit() { emitted_ += emit_count_; }

 private:
  bool advance();  // n += 1 virtual frame; true when a window is due
  int T_, hop_, emit0_;
  std::vector<float> ring_;    // [T, 72]: real frame f at slot f % T
  std::vector<float> window_;  // [T, 72]
  int64_t n_ = 0;              // virtual frames (real + padding) so far
  int64_t received_ = 0, emitted_ = 0;
  bool finished_ = false;
  int64_t emit_frame_ = 0;
  int emit_pos_ = 0, emit_count_ = 0;
};

// One emitted frame. The pointers are valid during the callback, or until the next
// poll() / push() for a polled pose.
struct StreamPose {
  int64_t frame = 0;
  const float* head_out = nullptr;  // [138]: rot6d [15,6] | pos [15,3] | root_vel [3]
  const float* rotmat = nullptr;    // [15, 3, 3], columns b1 b2 b3 (SPEC §7)
  const float* sigma = nullptr;     // [72]
};
using PoseCallback = std::function<void(const StreamPose&)>;

struct StreamOptions {
  int threads = 1;
  // How the windows run (SessionOptions): a waiting thread's spin before it sleeps (0:
  // never spin, what a battery-powered device with two threads may want: each hop's
  // waits then sleep), and whether the session times all threads against the caller
  // alone and runs the faster. Same bits either way.
  int spin_us = team::kDefaultSpinUs;
  bool adapt_threads = true;
  // Poses are delivered to `on_pose` when set; otherwise they wait in a queue of
  // `queue_capacity` frames (0: T + stream_hop, enough for everything finish() emits).
  PoseCallback on_pose;
  int queue_capacity = 0;
};

class Stream {
 public:
  // Online models only (SPEC §8). The Model behind `cm` must outlive the stream.
  Stream(std::shared_ptr<const CompiledModel> cm, StreamOptions opt = {});

  // One raw frame [6, 12]: world-frame accelerations (m/s², gravity removed) and
  // sensor-to-world rotations, sensor order of SPEC §1. Validated (check_frame), then
  // normalised. Throws Error, leaving the stream unchanged, on a bad reading, after
  // finish(), or when a run is due and the poll queue lacks room for stream_hop poses.
  void push(const float* raw);
  // The same with an already normalised frame (SPEC §1 output).
  void push_normalized(const float* imu);
  // End of stream: pads and runs until every real frame has been delivered. Throws
  // (stream unchanged) when the poll queue lacks room for the pending frames.
  void finish();

  // Poll mode: the oldest undelivered pose, false when none.
  bool poll(StreamPose& out);
  size_t queued() const { return q_count_; }

  int64_t frames_in() const { return core_.received(); }
  int64_t frames_out() const { return core_.emitted(); }
  int64_t windows() const { return windows_; }
  bool finished() const { return core_.finished(); }
  const Config& config() const { return cm_->config(); }

 private:
  void accept(const float* imu);
  const WindowOutputs& run_window();
  void run_and_deliver();
  std::shared_ptr<const CompiledModel> cm_;
  StreamOptions opt_;
  Session session_;
  StreamCore core_;
  std::vector<float> norm_;  // [72]
  // SPEC §3 per frame, computed once: real frame f's sensor.out and σ rows at slot f % T.
  std::vector<float> enc_out_;    // [T, C]
  std::vector<float> enc_sigma_;  // [T, 72]
  int64_t encoded_ = 0;           // real frames [0, encoded_) have been encoded
  // Poll queue: fixed ring of poses, each sigma | head_out | rotmat.
  int pose_floats_ = 0;        // 72 + 138 + 135
  std::vector<float> q_data_;  // [capacity, pose_floats_]
  std::vector<int64_t> q_frame_;
  size_t q_cap_ = 0, q_head_ = 0, q_count_ = 0;
  int64_t windows_ = 0;
};

}  // namespace imutext
