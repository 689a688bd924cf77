// imutext bench: the planned window graph timed in-process (--profile: per-op kinds and
// GEMM shapes); --stream is bench_stream.cpp.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "bench/machine.h"
#include "model/drivers/preprocess.h"
#include "model/graph/session.h"
#include "model/io/params.h"
#include "tools/cli/bench_stream.h"
#include "tools/cli/cli_common.h"

namespace imutext::cli {

namespace {

// A fixed, deterministic input window: small accelerations, rotations about one axis.
std::vector<float> bench_window(const Config& cfg) {
  const int F = cfg.imu_floats();
  std::vector<float> raw(static_cast<size_t>(cfg.frames) * F), imu(raw.size());
  for (int t = 0; t < cfg.frames; ++t)
    for (int s = 0; s < 6; ++s) {
      float* f = raw.data() + t * F + s * 12;
      const float a = 0.02f * t + 0.3f * s, ca = std::cos(a), sa = std::sin(a);
      f[0] = std::sin(0.1f * t + s), f[1] = std::cos(0.07f * t), f[2] = 0.5f * std::sin(0.05f * t * s);
      const float R[9] = {ca, -sa, 0, sa, ca, 0, 0, 0, 1};
      std::copy_n(R, 9, f + 3);
    }
  normalize_imu(raw.data(), cfg.frames, cfg.acc_scale, imu.data());
  return imu;
}

// The machine's limits for one plan on `threads` threads: the FMA (or bf16 dot) peak
// of that many cores, the read bandwidth of activations (L2-resident, 256 KB a
// thread) and of the weights (the plan's packed bytes, split across the threads: the
// level a window streams them from).
struct Roofline {
  int threads;
  double gflops, gemm_gflops;  // per thread: float32 FMA peak; the GEMMs' (bf16 dot in bf16 mode)
  size_t weights;              // packed bytes
  double act_gbs, weight_gbs;  // aggregate over the threads

  // A row-split GEMM has every thread read all its weights; a panel split shares them.
  double weight_traffic(const plan::Op& o, const plan::Vars& v) const {
    const bool by_rows = o.code == plan::OpCode::kLinear && o.gemm_m(v) >= plan::gemm_row_split(o.w.type);
    return o.weight_bytes() * (by_rows ? threads : 1);
  }
  bench::Bound bound(const plan::Op& o, const plan::Vars& v) const {
    const double peak =
        (o.kind == OpKind::kGemm ? gemm_gflops : gflops) * (o.split == plan::Split::kThread0 ? 1 : threads);
    const double bw_scale =
        o.split == plan::Split::kThread0 ? 1.0 / threads : 1.0;  // one thread: its share of the bandwidth
    return bench::roofline(o.flops(v), peak, weight_traffic(o, v), weight_gbs * bw_scale,
                           o.bytes_read(v) - o.weight_bytes(), act_gbs * bw_scale);
  }
  bool weights_dominate(const plan::Op& o, const plan::Vars& v) const {
    return weight_traffic(o, v) / weight_gbs > (o.bytes_read(v) - o.weight_bytes()) / act_gbs;
  }
  void print() const {
    std::printf(
        "roofline, %d thread%s: peak %.1f GFLOP/s per thread (FMA%s); reads: activations %.1f GB/s (L2, 256 KB a "
        "thread), weights %.1f GB/s (%.1f MB packed, %.1f MB a thread: %s)\n",
        threads, threads > 1 ? "s" : "", gflops,
        gemm_gflops != gflops ? (", GEMMs " + std::to_string(static_cast<int>(gemm_gflops)) + " bf16 dot").c_str() : "",
        act_gbs, weight_gbs, weights / 1e6, weights / 1e6 / threads, bench::level_name(weights / threads, threads));
  }
};

Roofline measure_roofline(const CompiledModel& cm, int threads) {
  Roofline r{};
  r.threads = threads;
  r.gflops = bench::peak_gflops();
  const bool dot = cm.precision() == Precision::kBf16 && cm.isa() == Isa::kAvx512 && has_avx512_bf16();
  r.gemm_gflops = dot ? bench::peak_bf16_gflops() : r.gflops;
  r.weights = cm.packed_bytes();
  r.act_gbs = bench::read_bandwidth_gbs(256 << 10, threads);
  r.weight_gbs = bench::read_bandwidth_gbs(r.weights / threads, threads);
  return r;
}

}  // namespace

int cmd_bench(const Args& a) {
  // The two modes' own options: one given to the other mode is an error, not ignored.
  for (const char* o : {"runs", "labels", "profile"})
    if (a.has("stream") && a.has(o)) throw Error(std::string("--") + o + " is for window benchmarks, not --stream");
  for (const char* o : {"hops", "realtime"})
    if (!a.has("stream") && a.has(o)) throw Error(std::string("--") + o + " is for --stream");
  if (a.has("stream")) {  // SPEC §8 streaming: per-hop latency, CPU per second of input
    const Model model = Model::load(a.need("weights"));
    const int hops = int_option(a, "hops", 10000, 1, 100000000);
    const int rt = int_option(a, "realtime", 10, 0, 100000);
    return bench_stream(model, int_option(a, "threads", 1, 1, 256), hops, rt, spin_option(a), compile_options(a));
  }
  const Model model = Model::load(a.need("weights"));
  const Config& cfg = model.config;
  const int threads = int_option(a, "threads", 2, 1, 256);
  const int runs = int_option(a, "runs", 1000, 1, 10000000);
  const int nl = int_option(a, "labels", 8, 0, cfg.max_labels);
  const CompileOptions opt = compile_options(a);
  const auto cm = CompiledModel::compile(model, opt.isa, opt.precision);
  const int spin = spin_option(a);
  // The timed session computes every window whole (its labels are the same every window,
  // which reuse_text would skip); an offline model's text reuse is timed after it.
  Session s(cm, {.threads = threads, .spin_us = spin, .reuse_text = false});
  Session prof(cm, {.threads = threads, .profile = true, .spin_us = spin});
  const std::vector<float> imu = bench_window(cfg);
  WindowLabels labels;
  if (cfg.offline()) {  // bank-style labels: fixed pseudo-random CLIP features
    labels.n = nl;
    labels.clip.resize(static_cast<size_t>(nl) * cfg.text->width);
    for (size_t i = 0; i < labels.clip.size(); ++i) labels.clip[i] = std::sin(0.37f * i);
    for (int i = 0; i < nl; ++i) labels.group.push_back(i % 2), labels.time.push_back(10.f * i);
  }
  const WindowLabels* lb = cfg.offline() ? &labels : nullptr;
  // `runs` timed windows after a warm-up, sorted (ms)
  // (and how many of them the adaptive team ran on the caller's thread alone)
  uint64_t solo = 0;
  auto time_windows = [&](Session& session) {
    for (int i = 0; i < std::min(50, runs); ++i) session.run(imu.data(), lb);
    const uint64_t solo0 = session.team().solo_runs();
    std::vector<double> t(runs);
    for (int i = 0; i < runs; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      session.run(imu.data(), lb);
      t[i] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    }
    solo = session.team().solo_runs() - solo0;
    std::sort(t.begin(), t.end());
    return t;
  };
  const std::vector<double> ms = time_windows(s);
  const uint64_t timed_solo = solo;
  const double med = ms[ms.size() / 2], p99 = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
  double reuse_med = 0;  // offline: windows with the previous window's labels (SessionOptions::reuse_text)
  if (cfg.offline()) {
    Session r(cm, {.threads = threads, .spin_us = spin});
    const std::vector<double> rm = time_windows(r);
    reuse_med = rm[rm.size() / 2];
  }
  const double flops = cm->window_flops(cfg.offline() ? nl : 0);
  if (a.has("profile")) {  // a separate session, so the timed runs carry no clock reads
    for (int i = 0; i < runs; ++i) prof.run(imu.data(), lb);
    const SessionProfile& p = prof.profile();
    double total = 0;
    for (double v : p.ms) total += v;
    std::printf("per-op breakdown (thread 0, %ld windows, %.3f ms per window):\n", p.windows, total / p.windows);
    for (int k = 0; k < static_cast<int>(OpKind::kCount); ++k)
      std::printf("  %-13s %7.3f ms  %5.1f %%\n", op_kind_name(static_cast<OpKind>(k)), p.ms[k] / p.windows,
                  100 * p.ms[k] / total);
    // Every op of the plan, in order: where the window's time goes, op by op, against
    // its own roofline bound, and each thread's wait at the barrier after it.
    const plan::Plan& pl = cm->plan();
    const plan::Vars vars = CompiledModel::vars(cfg, cfg.offline() ? nl : 0);
    const Roofline roof = measure_roofline(*cm, threads);
    roof.print();
    std::printf(
        "per op (thread 0's time; bound: FLOPs at the peak or bytes at their level's bandwidth, whichever is longer; "
        "wait: each thread's barrier wait after the op):\n");
    std::printf("  %3s %-36s %-12s %-18s %9s %8s %7s %8s %6s %-8s %s\n", "#", "op", "kind", "M x K -> N", "us/window",
                "GFLOP/s", "GB/s", "bound_us", "%bound", "limit", "wait_us by thread");
    double sum_us = 0, sum_bound = 0, sum_bound_mem = 0, sum_us_mem = 0;
    for (size_t i = 0; i < pl.ops.size(); ++i) {
      const plan::Op& o = pl.ops[i];
      if (o.trace_only) continue;
      const double us = 1e3 * p.op_ms[i] / p.windows;
      char shape[32] = "";
      if (o.kind == OpKind::kGemm || o.kind == OpKind::kNorm)
        std::snprintf(shape, sizeof shape, "%d x %d -> %d", o.kind == OpKind::kGemm ? o.gemm_m(vars) : o.M.at(vars),
                      o.K, o.kind == OpKind::kNorm ? o.K : o.N);
      const bench::Bound b = roof.bound(o, vars);
      const double bus = 1e6 * b.seconds();
      sum_us += us, sum_bound += bus;
      if (b.memory_bound()) sum_bound_mem += bus, sum_us_mem += us;
      std::string waits;
      for (int t = 0; t < p.threads; ++t) {
        char w[16];
        std::snprintf(w, sizeof w, "%s%.1f", t ? " / " : "", 1e3 * p.wait(t, i) / p.windows);
        waits += w;
      }
      const bool bounded = bus > 0;
      std::printf("  %3zu %-36.36s %-12s %-18s %9.1f %8.1f %7.1f %8.1f %6s %-8s %s\n", i, o.label.c_str(),
                  op_kind_name(o.kind), shape, us, us > 0 ? o.flops(vars) / (us * 1e3) : 0.0,
                  us > 0 ? o.bytes_read(vars) / (us * 1e3) : 0.0, bus,
                  bounded && us > 0 ? std::to_string(static_cast<int>(100 * bus / us + 0.5)).c_str() : "-",
                  !bounded                         ? "-"
                  : !b.memory_bound()              ? "compute"
                  : roof.weights_dominate(o, vars) ? "weights"
                                                   : "acts",
                  pl.ops[i].barrier_after ? waits.c_str() : "");
    }
    double waited = 0;
    for (int t = 0; t < p.threads; ++t)
      for (size_t i = 0; i < pl.ops.size(); ++i) waited += p.wait(t, i);
    std::printf(
        "roofline window: %.3f ms (%.3f ms of it in memory-bound ops); ops ran %.3f ms (memory-bound ops %.3f ms), "
        "%.1f %% of their bound; barrier waits %.3f ms per thread per window\n",
        sum_bound / 1e3, sum_bound_mem / 1e3, sum_us / 1e3, sum_us_mem / 1e3, sum_us > 0 ? 100 * sum_bound / sum_us : 0,
        waited / p.threads / p.windows);
    // GFLOP/s: the whole GEMM's work over thread 0's time in it (with N threads each
    // thread does about 1/N of it; compare 1-thread rows with bench "gemm/…[/cold]").
    std::printf("per GEMM shape (thread 0; GFLOP/s = whole GEMM / thread 0's time):\n");
    std::printf("  %-16s %6s %10s %8s\n", "M x K -> N", "calls", "us/window", "GFLOP/s");
    for (const SessionProfile::Gemm& g : p.gemms) {
      const double per_call_ms = g.ms / g.calls;
      std::printf("  %4d x %4d -> %4d %6.1f %10.1f %8.1f\n", g.M, g.K, g.N, static_cast<double>(g.calls) / p.windows,
                  1e3 * g.ms / p.windows, 2.0 * g.M * g.K * g.N / (per_call_ms * 1e6));
    }
  }
  std::printf("model    %s (%s%s)\n", model.path.c_str(), cfg.offline() ? "offline, labels " : "online",
              cfg.offline() ? std::to_string(nl).c_str() : "");
  std::printf("isa      %s, precision %s, threads %d (spin %d us), runs %d\n", std::string(isa_name(cm->isa())).c_str(),
              precision_name(cm->precision()), threads, spin, runs);
  if (threads > 1)  // the adaptive team's choice (SessionOptions::adapt_threads, model/graph/team.h)
    std::printf("threads  %lu of the %d timed windows ran on one thread (adaptive), the rest on %d\n",
                static_cast<unsigned long>(timed_solo), runs, threads);
  std::printf("work     %.1f MFLOP per window\n", flops / 1e6);
  std::printf("window   median %.3f ms, p99 %.3f ms, min %.3f ms\n", med, p99, ms.front());
  if (cfg.offline())
    std::printf("reuse    median %.3f ms with the previous window's labels (text encoder skipped)\n", reuse_med);
  std::printf("median_ms=%.4f p99_ms=%.4f gflops=%.1f\n", med, p99, flops / (med * 1e6));
  return 0;
}

}  // namespace imutext::cli
