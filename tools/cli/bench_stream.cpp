// imutext bench --stream (see bench_stream.h).
//
// Latency: frames are pushed back to back; a push that runs a window is a hop, timed
// with steady_clock around push() (normalisation, ring, window copy, the new frames'
// sensor encoder, graph, delivery), and with the process CPU clock (on a shared, loaded
// machine wall time includes time descheduled; CPU time does not). The window alone
// (Session::run) is timed on both clocks too, for the hop / window ratio.
// CPU: (1) process CPU time of the back-to-back run per second of 60 Hz input; (2) a
// paced run: one frame every 1/60 s (absolute sleeps) for realtime_s seconds, process
// CPU time (all threads, including the team's spinning before it sleeps between hops) per wall second.
#include "tools/cli/bench_stream.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <thread>
#include <vector>

#include "model/drivers/stream.h"
#include "model/graph/preprocess.h"
#include "model/graph/session.h"

namespace imutext {

namespace {
double cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

// A cyclic synthetic raw sequence: valid rotations, m/s² accelerations.
std::vector<float> frames(int n) {
  constexpr int F = Config::imu_floats();
  std::vector<float> raw(static_cast<size_t>(n) * F);
  for (int f = 0; f < n; ++f)
    for (int s = 0; s < 6; ++s) {
      float* x = raw.data() + static_cast<size_t>(f) * F + s * 12;
      const float a = 0.013f * f + 0.7f * s, b = 0.009f * f - 0.3f * s;
      const float ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b);
      const float R[9] = {ca * cb, -sa, ca * sb, sa * cb, ca, sa * sb, -sb, 0, cb};  // Rz(a)·Ry(b)
      x[0] = 2 * std::sin(0.05f * f + s), x[1] = std::cos(0.031f * f), x[2] = 0.5f * std::sin(0.02f * f * s);
      std::copy_n(R, 9, x + 3);
    }
  return raw;
}

double pct(const std::vector<double>& v, double p) {  // v sorted
  return v[std::min(v.size() - 1, static_cast<size_t>(p * v.size()))];
}
}  // namespace

int bench_stream(const Model& model, int threads, int hops, double realtime_s, int spin_us, CompileOptions opt) {
  const Config& cfg = model.config;
  if (cfg.offline()) throw Error(model.path + ": bench --stream needs an online model");
  const auto cm = CompiledModel::compile(model, opt.isa, opt.precision);
  const int cycle = 600;
  const std::vector<float> raw = frames(cycle);

  // Median window time of the graph alone (the reference for the per-hop p99).
  std::vector<double> win, win_cpu;  // wall and process CPU time per window
  {
    Session s(cm, {.threads = threads, .spin_us = spin_us});
    std::vector<float> imu(static_cast<size_t>(cfg.frames) * cfg.imu_floats());
    normalize_imu(raw.data(), cfg.frames, cfg.acc_scale, imu.data());
    const int runs = std::max(200, std::min(2000, hops / 5));
    for (int i = 0; i < 50; ++i) s.run(imu.data());
    for (int i = 0; i < runs; ++i) {
      const double p0 = cpu_seconds();
      const auto t0 = std::chrono::steady_clock::now();
      s.run(imu.data());
      win.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      win_cpu.push_back(1e3 * (cpu_seconds() - p0));
    }
    std::sort(win.begin(), win.end());
    std::sort(win_cpu.begin(), win_cpu.end());
  }

  double sink = 0;
  Stream st(cm,
            {.threads = threads, .spin_us = spin_us, .on_pose = [&](const StreamPose& p) { sink += p.head_out[0]; }});
  const int64_t total = static_cast<int64_t>(hops) * cfg.stream_hop + cfg.frames;
  std::vector<double> hop_ms, other_ms, hop_cpu_ms;
  hop_ms.reserve(hops + cfg.frames);
  hop_cpu_ms.reserve(hops + cfg.frames);
  const double c0 = cpu_seconds();
  const auto w0 = std::chrono::steady_clock::now();
  for (int64_t f = 0; f < total; ++f) {
    const int64_t before = st.windows();
    const bool hop = (f + 1) % cfg.stream_hop == 0;  // only these can run a window
    const double p0 = hop ? cpu_seconds() : 0;
    const auto t0 = std::chrono::steady_clock::now();
    st.push(raw.data() + static_cast<size_t>(f % cycle) * cfg.imu_floats());
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (st.windows() != before) hop_cpu_ms.push_back(1e3 * (cpu_seconds() - p0));
    (st.windows() != before ? hop_ms : other_ms).push_back(ms);
  }
  const double cpu_b2b = cpu_seconds() - c0;
  const double wall_b2b = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  // Drop the warm-up hops (the first T frames' worth).
  const size_t warm = std::min<size_t>(hop_ms.size() / 10, static_cast<size_t>(cfg.frames / cfg.stream_hop));
  std::vector<double> h(hop_ms.begin() + warm, hop_ms.end());
  std::sort(h.begin(), h.end());
  std::vector<double> hc(hop_cpu_ms.begin() + warm, hop_cpu_ms.end());
  std::sort(hc.begin(), hc.end());
  std::sort(other_ms.begin(), other_ms.end());
  const double input_s = static_cast<double>(total) / 60.0;

  double rt_cpu = 0, rt_wall = 0;
  int64_t late = 0;
  if (realtime_s > 0) {
    Stream rt(cm,
              {.threads = threads, .spin_us = spin_us, .on_pose = [&](const StreamPose& p) { sink += p.head_out[0]; }});
    const int64_t n = static_cast<int64_t>(realtime_s * 60);
    const auto start = std::chrono::steady_clock::now();
    const double rc0 = cpu_seconds();
    for (int64_t f = 0; f < n; ++f) {
      const auto due = start + std::chrono::nanoseconds(static_cast<int64_t>(f * 1e9 / 60));
      if (std::chrono::steady_clock::now() > due + std::chrono::milliseconds(1)) ++late;
      std::this_thread::sleep_until(due);
      rt.push(raw.data() + static_cast<size_t>(f % cycle) * cfg.imu_floats());
    }
    rt_cpu = cpu_seconds() - rc0;
    rt_wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }

  const double med = pct(h, 0.5), p99 = pct(h, 0.99), mx = h.back(), wmed = pct(win, 0.5);
  std::printf("model      %s (online), isa %s, precision %s, threads %d (spin %d us)\n", model.path.c_str(),
              std::string(isa_name(cm->isa())).c_str(), precision_name(cm->precision()), threads, spin_us);
  std::printf("window     graph alone: median %.4f ms over %zu runs (process CPU time: median %.4f ms)\n", wmed,
              win.size(), pct(win_cpu, 0.5));
  std::printf("hops       %zu timed (%zu warm-up dropped), every %d frames\n", h.size(), warm, cfg.stream_hop);
  std::printf("per hop    median %.4f ms, p99 %.4f ms, max %.4f ms (p99 / window median = %.2f)\n", med, p99, mx,
              p99 / wmed);
  std::printf(
      "per hop CPU process CPU time (all threads): median %.4f ms, p99 %.4f ms, max %.4f ms (median / window's = "
      "%.3f)\n",
      pct(hc, 0.5), pct(hc, 0.99), hc.back(), pct(hc, 0.5) / pct(win_cpu, 0.5));
  std::printf("other push median %.5f ms, max %.4f ms (%zu pushes)\n", pct(other_ms, 0.5), other_ms.back(),
              other_ms.size());
  std::printf("cpu        back-to-back: %.3f s CPU for %.1f s of 60 Hz input (%.1f s wall) = %.3f%% of one core\n",
              cpu_b2b, input_s, wall_b2b, 100 * cpu_b2b / input_s);
  if (realtime_s > 0)
    std::printf("cpu        paced 60 Hz: %.3f s CPU over %.1f s wall = %.3f%% of one core (%ld late frames)\n", rt_cpu,
                rt_wall, 100 * rt_cpu / rt_wall, static_cast<long>(late));
  std::printf(
      "hop_median_ms=%.4f hop_p99_ms=%.4f hop_max_ms=%.4f window_median_ms=%.4f window_cpu_median_ms=%.4f "
      "hop_cpu_median_ms=%.4f hop_cpu_p99_ms=%.4f cpu_pct_b2b=%.3f cpu_pct_paced=%.3f\n",
      med, p99, mx, wmed, pct(win_cpu, 0.5), pct(hc, 0.5), pct(hc, 0.99), 100 * cpu_b2b / input_s,
      realtime_s > 0 ? 100 * rt_cpu / rt_wall : -1.0);
  return std::isfinite(sink) ? 0 : 1;
}

}  // namespace imutext
