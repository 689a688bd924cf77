#include "model/drivers/stream.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "model/graph/preprocess.h"

namespace imutext {

namespace {
constexpr int kFrame = Config::imu_floats();  // 72 per frame
}  // namespace

// ---- StreamCore: the SPEC §8 emission rule ------------------------------------------------

StreamCore::StreamCore(const Config& cfg)
    : T_(cfg.frames),
      hop_(cfg.stream_hop),
      emit0_(cfg.stream_emit),
      ring_(static_cast<size_t>(cfg.frames) * kFrame),
      window_(static_cast<size_t>(cfg.frames) * kFrame) {
  if (hop_ < 1 || emit0_ < 0 || emit0_ + hop_ > T_)
    throw Error("stream: need stream_hop >= 1 and 0 <= stream_emit <= frames - stream_hop");
}

bool StreamCore::would_run_next() const {
  const int64_t n = n_ + 1;
  return n % hop_ == 0 && n - T_ + emit0_ + hop_ > 0;
}

bool StreamCore::advance() {
  ++n_;
  if (n_ % hop_ != 0) return false;
  // Window [n−T, n) emits positions emit0 … emit0+hop−1 = frames n−T+emit0+k; only real
  // frames (0 ≤ f < received) are emitted.
  const int64_t first = n_ - T_ + emit0_;
  const int64_t lo = std::max<int64_t>(first, 0), hi = std::min<int64_t>(first + hop_, received_);
  if (hi <= lo) return false;  // nothing real to emit: no run
  if (lo != emitted_)
    throw Error("stream: internal error, frame " + std::to_string(lo) + " due while " + std::to_string(emitted_) +
                " frames were emitted");
  for (int i = 0; i < T_; ++i)
    std::copy_n(ring_.data() + static_cast<size_t>(frame_at(i) % T_) * kFrame, kFrame,
                window_.data() + static_cast<size_t>(i) * kFrame);
  emit_frame_ = lo;
  emit_pos_ = emit0_ + static_cast<int>(lo - first);
  emit_count_ = static_cast<int>(hi - lo);
  return true;
}

bool StreamCore::push(const float* frame) {
  if (finished_) throw Error("stream: frame " + std::to_string(received_) + " pushed after finish()");
  std::copy_n(frame, kFrame, ring_.data() + static_cast<size_t>(received_ % T_) * kFrame);
  ++received_;
  return advance();
}

void StreamCore::finish() {
  if (finished_) throw Error("stream: finish() called twice");
  if (received_ == 0) throw Error("stream: finish() with no frame pushed");
  finished_ = true;
}

bool StreamCore::pad() {
  if (!finished_) throw Error("stream: pad() before finish()");
  while (emitted_ < received_)  // virtual frame n: a copy of the last real frame (frame_at)
    if (advance()) return true;
  return false;
}

// ---- Stream --------------------------------------------------------------------------------

Stream::Stream(std::shared_ptr<const CompiledModel> cm, StreamOptions opt)
    : cm_(std::move(cm)),
      opt_(std::move(opt)),
      session_(cm_, {.threads = opt_.threads, .spin_us = opt_.spin_us, .adapt_threads = opt_.adapt_threads}),
      core_(cm_->config()),
      norm_(kFrame),
      enc_out_(static_cast<size_t>(cm_->config().frames) * cm_->config().dim),
      enc_sigma_(static_cast<size_t>(cm_->config().frames) * cm_->config().sigma_floats()) {
  const Config& cfg = cm_->config();
  pose_floats_ = cfg.sigma_floats() + cfg.head_out() + cfg.rotmat_floats();
  if (cfg.offline())
    throw Error(cm_->model().path + ": streaming (SPEC §8) is for online models; this one has text and fusion");
  if (!opt_.on_pose) {
    if (opt_.queue_capacity < 0) throw Error("stream: queue_capacity must be >= 0");
    q_cap_ = opt_.queue_capacity ? static_cast<size_t>(opt_.queue_capacity)
                                 : static_cast<size_t>(cfg.frames + cfg.stream_hop);
    if (q_cap_ < static_cast<size_t>(cfg.stream_hop))
      throw Error("stream: queue_capacity " + std::to_string(q_cap_) + " is below stream_hop " +
                  std::to_string(cfg.stream_hop));
    q_data_.resize(q_cap_ * pose_floats_);
    q_frame_.resize(q_cap_);
  }
}

// The due window's emitted frames as Session::run would compute them, each frame's
// sensor encoder run once and the plan's tail (the last block's MLP, the restore, the
// head) only on the units holding the emitted frames. The real frames not yet encoded,
// [max(encoded, window start), received), sit at consecutive window positions; their
// rows go to the cache, then the window's T rows are gathered from it (padding positions
// take frame 0's or the last frame's rows: identical inputs, identical rows).
const WindowOutputs& Stream::run_window() {
  const int T = cm_->config().frames, C = cm_->config().dim, F = cm_->config().sigma_floats();
  const int64_t start = core_.window_start(), from = std::max(encoded_, start), to = core_.received();
  if (to > from) {
    const int count = static_cast<int>(to - from);
    const Session::SensorRows r =
        session_.encode_frames(core_.window() + static_cast<size_t>(from - start) * kFrame, count);
    for (int k = 0; k < count; ++k) {
      const size_t slot = static_cast<size_t>((from + k) % T);
      std::copy_n(r.out + static_cast<size_t>(k) * C, C, enc_out_.data() + slot * C);
      std::copy_n(r.sigma + static_cast<size_t>(k) * F, F, enc_sigma_.data() + slot * F);
    }
    encoded_ = to;
  }
  const Session::SensorRows w = session_.window_rows();
  for (int i = 0; i < T; ++i) {
    const size_t slot = static_cast<size_t>(core_.frame_at(i) % T);
    std::copy_n(enc_out_.data() + slot * C, C, w.out + static_cast<size_t>(i) * C);
    std::copy_n(enc_sigma_.data() + slot * F, F, w.sigma + static_cast<size_t>(i) * F);
  }
  return session_.run_encoded(core_.emit_pos(), core_.emit_count());
}

void Stream::run_and_deliver() {
  const Config& cfg = cm_->config();
  const int S = cfg.sigma_floats(), Y = cfg.head_out(), R = cfg.rotmat_floats();
  const WindowOutputs& w = run_window();
  ++windows_;
  for (int k = 0; k < core_.emit_count(); ++k) {
    const int pos = core_.emit_pos() + k;
    const int64_t f = core_.emit_frame() + k;
    const float* sig = w.sigma.data() + static_cast<size_t>(pos) * S;
    const float* y = w.head_out.data() + static_cast<size_t>(pos) * Y;
    const float* r = w.rotmat.data() + static_cast<size_t>(pos) * R;
    if (opt_.on_pose) {
      opt_.on_pose(StreamPose{f, y, r, sig});
    } else {
      const size_t slot = (q_head_ + q_count_) % q_cap_;
      float* d = q_data_.data() + slot * pose_floats_;
      std::copy_n(sig, S, d);
      std::copy_n(y, Y, d + S);
      std::copy_n(r, R, d + S + Y);
      q_frame_[slot] = f;
      ++q_count_;
    }
  }
  core_.commit();
}

void Stream::accept(const float* imu) {
  if (!opt_.on_pose && core_.would_run_next() && q_cap_ - q_count_ < static_cast<size_t>(cm_->config().stream_hop))
    throw QueueFull("stream: poll queue full (" + std::to_string(q_count_) + " of " + std::to_string(q_cap_) +
                    " poses): poll() before pushing frame " + std::to_string(core_.received()));
  if (core_.push(imu)) run_and_deliver();
}

void Stream::push(const float* raw) {
  if (core_.finished()) throw Error("stream: frame " + std::to_string(core_.received()) + " pushed after finish()");
  check_frame(raw, core_.received(), "raw imu");
  normalize_imu(raw, 1, cm_->config().acc_scale, norm_.data());
  accept(norm_.data());
}

void Stream::push_normalized(const float* imu) {
  if (core_.finished()) throw Error("stream: frame " + std::to_string(core_.received()) + " pushed after finish()");
  check_frame(imu, core_.received(), "imu");
  accept(imu);
}

void Stream::finish() {
  if (core_.finished()) throw Error("stream: finish() called twice");
  if (core_.received() == 0) throw Error("stream: finish() with no frame pushed");
  if (!opt_.on_pose && q_cap_ - q_count_ < static_cast<size_t>(core_.pending()))
    throw QueueFull("stream: poll queue lacks room for the " + std::to_string(core_.pending()) +
                    " frames finish() emits (" + std::to_string(q_count_) + " of " + std::to_string(q_cap_) +
                    " queued): poll() first");
  core_.finish();
  while (core_.pad()) run_and_deliver();
}

bool Stream::poll(StreamPose& out) {
  if (q_count_ == 0) return false;
  const Config& cfg = cm_->config();
  const int S = cfg.sigma_floats(), Y = cfg.head_out();
  const float* d = q_data_.data() + q_head_ * pose_floats_;
  out = StreamPose{q_frame_[q_head_], d + S, d + S + Y, d};
  q_head_ = (q_head_ + 1) % q_cap_;
  --q_count_;
  return true;
}

}  // namespace imutext
