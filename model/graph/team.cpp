#include "model/graph/team.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <stdexcept>
#include <string>

namespace imutext::team {
namespace {

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

}  // namespace

Team::Team(int threads, int spin_us, bool adapt) : nt_(threads), spin_us_(spin_us), adapt_(adapt), active_(threads) {
  if (threads < 1) throw std::invalid_argument("team: threads must be >= 1, got " + std::to_string(threads));
  if (spin_us < 0) throw std::invalid_argument("team: spin_us must be >= 0, got " + std::to_string(spin_us));
  workers_.reserve(threads - 1);
  for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t] { worker(t); });
}

Team::~Team() {
  stop_ = true;  // published by the job_ change the workers acquire
  job_.fetch_add(1, std::memory_order_seq_cst);
  wake(job_);
  for (std::thread& w : workers_) w.join();
}

uint32_t Team::wait_change(const std::atomic<uint32_t>& word, uint32_t seen, int spin_us) {
  using clock = std::chrono::steady_clock;
  const clock::time_point until = clock::now() + std::chrono::microseconds(spin_us);
  for (unsigned i = 1;; ++i) {
    const uint32_t v = word.load(std::memory_order_acquire);
    if (v != seen) return v;
    cpu_relax();
    if (i % 64 == 0 && clock::now() >= until) break;  // a clock read per 64 pauses: ~1 % of the spin
  }
  // Sleep. The waker changes `word` then reads sleepers_; we count ourselves in, then
  // read `word` (inside wait()): with both sequentially consistent, either it sees us
  // and wakes us, or we see its change and do not sleep.
  sleepers_.fetch_add(1, std::memory_order_seq_cst);
  sleeps_.fetch_add(1, std::memory_order_relaxed);
  uint32_t v;
  while ((v = word.load(std::memory_order_seq_cst)) == seen) word.wait(seen, std::memory_order_seq_cst);
  sleepers_.fetch_sub(1, std::memory_order_seq_cst);
  return v;
}

void Team::wake(std::atomic<uint32_t>& word) {
  if (sleepers_.load(std::memory_order_seq_cst) > 0) word.notify_all();
}

void Team::barrier() { barrier_spin(spin_us_); }

void Team::barrier_spin(int spin_us) {
  if (active_ == 1) return;
  const uint32_t gen = bar_.load(std::memory_order_acquire);
  // Each arrival releases its thread's writes into arrived_'s chain of RMWs; the last
  // arriver acquires them all and publishes them with the generation change.
  if (arrived_.fetch_add(1, std::memory_order_acq_rel) + 1 == static_cast<uint32_t>(nt_)) {
    arrived_.store(0, std::memory_order_relaxed);
    bar_.fetch_add(1, std::memory_order_seq_cst);
    wake(bar_);
  } else {
    wait_change(bar_, gen, spin_us);
  }
}

void Team::run(void (*fn)(void*, int), void* ctx) {
  if (nt_ == 1) return fn(ctx, 0);
  // The mode this run: the current one, the other on a probe run.
  const uint64_t n = ++runs_;
  const bool probe = adapt_ && (n == 16 || n % kProbeRuns == 0 || probe_next_);
  probe_next_ = false;
  const bool alone = adapt_ && (alone_ != probe);
  const auto t0 = std::chrono::steady_clock::now();
  if (alone) {
    active_ = 1;
    ++solo_total_;
    fn(ctx, 0);
  } else {
    active_ = nt_;
    fn_ = fn, ctx_ = ctx;
    job_.fetch_add(1, std::memory_order_seq_cst);
    wake(job_);
    barrier_spin(start_spin_us());  // every worker awake (kStartSpinUs)
    fn(ctx, 0);
    barrier();  // the join: every worker has finished fn
  }
  if (!adapt_) return;
  const double ns = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
  const auto mean = [this] {  // of the current mode's last (up to 8) runs
    const size_t k = std::min<size_t>(recent_n_, recent_.size());
    double s = 0;
    for (size_t i = 0; i < k; ++i) s += recent_[i];
    return k ? s / static_cast<double>(k) : 0.0;
  };
  if (probe) {
    // The probe against the current mode's mean of its last runs (its first, cold runs
    // age out): only a probe 10 % faster switches. The mean, not the median: a mode
    // whose runs are fast but every few a time slice late (two threads while another
    // process holds a core) has a good median and a bad tail, and the tail is what p99
    // sees (bench/RESULTS.md, "Adaptive threads: the mean").
    const double m = mean();
    if (m > 0 && ns < 0.9 * m) {
      alone_ = alone;
      before_ = other_ = m;
    } else {
      other_ = ns;
    }
    recent_n_ = 0;  // the next decision waits for 8 runs of the mode it keeps
    return;
  }
  recent_[recent_n_++ % recent_.size()] = ns;
  const size_t full = std::min<size_t>(recent_n_, recent_.size());
  if (before_ > 0) {
    // Trying the mode a probe switched to: back at once after a run twice the old
    // mode's mean, or after 8 runs whose mean is worse than it (the probe was lucky).
    if (ns > 2 * before_ || (full == recent_.size() && mean() > before_)) {
      other_ = mean();
      alone_ = !alone_;
      recent_n_ = 0;
      before_ = 0;
    } else if (full == recent_.size()) {
      before_ = 0;  // kept
    }
    return;
  }
  // A tail: the last 8 runs' mean more than twice their median, and worse than the other
  // mode's last time. Try the other mode at the next run rather than at the next
  // periodic probe, up to kProbeRuns runs away.
  if (full == recent_.size() && other_ > 0 && mean() > other_) {
    std::array<double, 8> r = recent_;
    std::nth_element(r.begin(), r.begin() + 4, r.end());
    if (mean() > 2 * r[4]) probe_next_ = true;
  }
}

void Team::worker(int tid) {
  uint32_t seen = 0;
  for (;;) {
    seen = wait_change(job_, seen, spin_us_);
    if (stop_) return;
    barrier_spin(start_spin_us());
    fn_(ctx_, tid);
    barrier();
  }
}

}  // namespace imutext::team
