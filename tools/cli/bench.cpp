// imutext bench: the planned window graph timed in-process (--profile: per-op kinds and
// GEMM shapes); --stream is bench_stream.cpp.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "kernels/common/machine.h"
#include "model/graph/preprocess.h"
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

// The machine's limits for one plan on `threads` threads: the FMA (or bf16/int8 dot) peak
// of that many cores, the read bandwidth of activations (L2-resident, 256 KB a
// thread) and of the weights (the plan's packed bytes, split across the threads: the
// level a window streams them from).
struct Roofline {
  int threads;
  double gflops, gemm_gflops;  // per thread: float32 FMA peak; the GEMMs' (bf16 or int8 dot)
  const char* gemm_peak;       // what gemm_gflops is ("" when the FMA peak)
  size_t weights;              // packed bytes
  double act_gbs, weight_gbs;  // aggregate over the threads

  // A row-split GEMM has every thread read all its weights; a panel split shares them.
  double weight_traffic(const plan::Op& o, const plan::Vars& v) const {
    const bool by_rows = o.code == plan::OpCode::kLinear && o.M.at(v) >= plan::gemm_row_split(o.w.type);
    return o.weight_bytes() * (by_rows ? threads : 1);
  }
  machine::Bound bound(const plan::Op& o, const plan::Vars& v) const {
    const double peak =
        (o.kind == OpKind::kGemm ? gemm_gflops : gflops) * (o.split == plan::Split::kThread0 ? 1 : threads);
    const double bw_scale =
        o.split == plan::Split::kThread0 ? 1.0 / threads : 1.0;  // one thread: its share of the bandwidth
    return machine::roofline(o.flops(v), peak, weight_traffic(o, v), weight_gbs * bw_scale,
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
        *gemm_peak ? (", GEMMs " + std::to_string(static_cast<int>(gemm_gflops)) + " " + gemm_peak).c_str() : "",
        act_gbs, weight_gbs, weights / 1e6, weights / 1e6 / threads, machine::level_name(weights / threads, threads));
  }
};

Roofline measure_roofline(const CompiledModel& cm, int threads) {
  Roofline r{};
  r.threads = threads;
  r.gflops = machine::peak_gflops();
  // The GEMMs' own peak where the precision has dot-product instructions here.
  const bool bf16_dot = cm.precision() == Precision::kBf16 && cm.isa() == Isa::kAvx512 && has_avx512_bf16();
  const bool i8_dot = cm.precision() == Precision::kInt8 && std::string_view(machine::peak_i8_isa()) != "none";
  r.gemm_gflops = bf16_dot ? machine::peak_bf16_gflops() : i8_dot ? machine::peak_i8_gops() : r.gflops;
  r.gemm_peak = bf16_dot ? "bf16 dot" : i8_dot ? machine::peak_i8_isa() : "";
  r.weights = cm.packed_bytes();
  r.act_gbs = machine::read_bandwidth_gbs(256 << 10, threads);
  r.weight_gbs = machine::read_bandwidth_gbs(r.weights / threads, threads);
  return r;
}

// An offline model's bank-style labels: fixed pseudo-random CLIP features.
struct BenchLabels {
  WindowLabels labels;
  bool offline;
  BenchLabels(const Config& cfg, int nl) : offline(cfg.offline()) {
    if (!offline) return;
    labels.n = nl;
    labels.clip.resize(static_cast<size_t>(nl) * cfg.text->width);
    for (size_t i = 0; i < labels.clip.size(); ++i) labels.clip[i] = std::sin(0.37f * i);
    for (int i = 0; i < nl; ++i) labels.group.push_back(i % 2), labels.time.push_back(10.f * i);
  }
  const WindowLabels* get() const { return offline ? &labels : nullptr; }
};

void warm_up(Session& s, const std::vector<float>& imu, const WindowLabels* lb, int runs) {
  for (int i = 0; i < std::min(50, runs); ++i) s.run(imu.data(), lb);
}
// n timed windows of s appended to t (ms).
void time_into(Session& s, const std::vector<float>& imu, const WindowLabels* lb, int n, std::vector<double>& t) {
  for (int i = 0; i < n; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    s.run(imu.data(), lb);
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
}

double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Median, p99 and minimum of window times already sorted (ms).
struct Times {
  double med, p99, min;
};
Times times_of(const std::vector<double>& sorted) {
  return {sorted[sorted.size() / 2], sorted[std::min(sorted.size() - 1, sorted.size() * 99 / 100)], sorted.front()};
}

void print_model(const Model& model, int nl) {
  const Config& cfg = model.config;
  std::printf("model    %s (%s%s)\n", model.path.c_str(), cfg.offline() ? "offline, labels " : "online",
              cfg.offline() ? std::to_string(nl).c_str() : "");
}

// The machine-readable last line's first fields.
std::string summary_fields(const Times& t, double flops) {
  char kv[96];
  std::snprintf(kv, sizeof kv, "median_ms=%.4f p99_ms=%.4f gflops=%.1f", t.med, t.p99, flops / (t.med * 1e6));
  return kv;
}

// The team's count of windows it ran on the caller's thread alone (model/graph/team.h).
void print_solo(uint64_t solo, int runs, int threads, bool adapt) {
  std::printf("threads  %lu of the %d timed windows ran on one thread (%s), the rest on %d\n",
              static_cast<unsigned long>(solo), runs, adapt ? "adaptive" : "--no-adapt", threads);
}

// --precision P[,P…]: one precision (compile_options checks it), or a list that
// `bench` times in one run: each named once.
std::vector<Precision> precision_list(const Args& a) {
  std::vector<Precision> out;
  if (!a.has("precision")) return {Precision::kF32};
  const std::string& v = a.opt.at("precision");
  if (v.find(',') == std::string::npos) return {compile_options(a).precision};
  size_t at = 0;
  while (at <= v.size()) {
    const size_t end = std::min(v.find(',', at), v.size());
    const Precision p = parse_precision(v.substr(at, end - at), "--precision", kGraphPrecisions);
    if (std::find(out.begin(), out.end(), p) != out.end())
      throw Error("--precision " + v + " names " + precision_name(p) + " twice");
    out.push_back(p);
    at = end + 1;
  }
  return out;
}

// Several precisions in one run: each compiled, warmed up, then timed in kBlocks blocks
// of runs / kBlocks windows, the precisions alternating within a block and their order
// reversed block by block, so that a slow minute of a shared machine lands on every
// precision alike. Prints each one's median, p99 and lone-thread windows, and its
// ratio to the first: the median of the blocks' ratios of medians (with their range)
// and the ratio of the whole runs' medians.
int bench_precisions(const Model& model, int threads, int runs, int nl, int spin, bool adapt, Isa isa,
                     const std::vector<Precision>& precisions) {
  constexpr int kBlocks = 10;
  const Config& cfg = model.config;
  const size_t np = precisions.size();
  std::vector<std::shared_ptr<const CompiledModel>> cms;
  std::vector<std::unique_ptr<Session>> sessions;
  for (Precision p : precisions) {
    cms.push_back(CompiledModel::compile(model, isa, p));
    sessions.push_back(std::make_unique<Session>(
        cms.back(), SessionOptions{.threads = threads, .spin_us = spin, .adapt_threads = adapt, .reuse_text = false}));
  }
  const std::vector<float> imu = bench_window(cfg);
  const BenchLabels bl(cfg, nl);
  const int blocks = std::min(kBlocks, runs), per = runs / blocks;
  std::vector<std::vector<double>> all(np), block_med(np);
  std::vector<uint64_t> solo(np);
  for (size_t i = 0; i < np; ++i) {
    warm_up(*sessions[i], imu, bl.get(), runs);
    solo[i] = sessions[i]->team().solo_runs();
  }
  for (int b = 0; b < blocks; ++b)
    for (size_t k = 0; k < np; ++k) {
      const size_t i = b % 2 == 0 ? k : np - 1 - k;
      std::vector<double> t;
      t.reserve(per);
      time_into(*sessions[i], imu, bl.get(), per, t);
      block_med[i].push_back(median_of(t));
      all[i].insert(all[i].end(), t.begin(), t.end());
    }
  print_model(model, nl);
  std::printf("isa      %s, threads %d (spin %d us), %d windows per precision in %d alternating blocks\n",
              std::string(isa_name(isa)).c_str(), threads, spin, per * blocks, blocks);
  std::string last;
  for (size_t i = 0; i < np; ++i) {
    std::vector<double>& t = all[i];
    std::sort(t.begin(), t.end());
    const Times tm = times_of(t);
    const double med = tm.med;
    const char* name = precision_name(precisions[i]);
    std::printf("window   %s median %.3f ms, p99 %.3f ms, min %.3f ms\n", name, med, tm.p99, tm.min);
    if (threads > 1) print_solo(sessions[i]->team().solo_runs() - solo[i], per * blocks, threads, adapt);
    if (i == 0) {
      last = summary_fields(tm, cms[0]->window_flops(cfg.offline() ? nl : 0));
      continue;
    }
    char kv[96];
    std::vector<double> r;
    for (int b = 0; b < blocks; ++b) r.push_back(block_med[i][b] / block_med[0][b]);
    const double whole = med / (all[0][all[0].size() / 2]);
    const auto [lo, hi] = std::minmax_element(r.begin(), r.end());
    std::printf("ratio    %s / %s %.3f (median of the %d blocks' ratios, %.3f–%.3f; of the whole runs' medians %.3f)\n",
                name, precision_name(precisions[0]), median_of(r), blocks, *lo, *hi, whole);
    std::snprintf(kv, sizeof kv, " %s_median_ms=%.4f %s_ratio=%.4f", name, med, name, median_of(r));
    last += kv;
  }
  std::printf("%s\n", last.c_str());
  return 0;
}

}  // namespace

int cmd_bench(const Args& a) {
  // The two modes' own options: one given to the other mode is an error, not ignored.
  for (const char* o : {"runs", "labels", "profile", "no-adapt"})
    if (a.has("stream") && a.has(o)) throw Error(std::string("--") + o + " is for window benchmarks, not --stream");
  for (const char* o : {"hops", "realtime"})
    if (!a.has("stream") && a.has(o)) throw Error(std::string("--") + o + " is for --stream");
  if (a.has("stream")) {  // SPEC §8 streaming: per-hop latency, CPU per second of input
    const Model model = Model::load(a.need("weights"));
    const int hops = int_option(a, "hops", 10000, 1, 100000000);
    const int rt = int_option(a, "realtime", 10, 0, 100000);
    return bench_stream(model, threads_option(a, 1), hops, rt, spin_option(a), compile_options(a));
  }
  const Model model = Model::load(a.need("weights"));
  const Config& cfg = model.config;
  const int threads = threads_option(a, 2);
  const int runs = int_option(a, "runs", 1000, 1, 10000000);
  const int nl = int_option(a, "labels", 8, 0, cfg.max_labels);
  const bool adapt = !a.has("no-adapt");
  const std::vector<Precision> precisions = precision_list(a);
  if (precisions.size() > 1) {
    if (a.has("profile"))
      throw Error("--profile times one precision, not a list (--precision " + a.opt.at("precision") + ")");
    return bench_precisions(model, threads, runs, nl, spin_option(a), adapt, isa_option(a), precisions);
  }
  const CompileOptions opt = compile_options(a);
  const auto cm = CompiledModel::compile(model, opt.isa, opt.precision);
  const int spin = spin_option(a);
  // The timed session computes every window whole (its labels are the same every window,
  // which reuse_text would skip); an offline model's text reuse is timed after it.
  Session s(cm, {.threads = threads, .spin_us = spin, .adapt_threads = adapt, .reuse_text = false});
  Session prof(cm, {.threads = threads, .profile = true, .spin_us = spin, .adapt_threads = adapt});
  const std::vector<float> imu = bench_window(cfg);
  const BenchLabels bl(cfg, nl);
  const WindowLabels* lb = bl.get();
  uint64_t solo = 0;  // how many timed windows the adaptive team ran on the caller's thread alone
  auto time_windows = [&](Session& session) {
    warm_up(session, imu, lb, runs);
    const uint64_t solo0 = session.team().solo_runs();
    std::vector<double> t;
    t.reserve(runs);
    time_into(session, imu, lb, runs, t);
    solo = session.team().solo_runs() - solo0;
    std::sort(t.begin(), t.end());
    return t;
  };
  const std::vector<double> ms = time_windows(s);
  const uint64_t timed_solo = solo;
  const Times tm = times_of(ms);
  const double med = tm.med;
  double reuse_med = 0;  // offline: windows with the previous window's labels (SessionOptions::reuse_text)
  if (cfg.offline()) {
    Session r(cm, {.threads = threads, .spin_us = spin, .adapt_threads = adapt});
    const std::vector<double> rm = time_windows(r);
    reuse_med = times_of(rm).med;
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
    // int8: the activations' quantization (SPEC §11, per row at run time), timed apart
    // inside each Linear; part of the gemm line above.
    double quant = 0;
    for (double v : p.quant_ms) quant += v;
    const bool int8 = cm->precision() == Precision::kInt8;
    if (int8)
      std::printf(
          "  %-13s %7.3f ms  %5.1f %% of gemm (the int8 activations' per-row quantization)\n", "  quantize",
          quant / p.windows,
          p.ms[static_cast<int>(OpKind::kGemm)] > 0 ? 100 * quant / p.ms[static_cast<int>(OpKind::kGemm)] : 0.0);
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
        std::snprintf(shape, sizeof shape, "%d x %d -> %d", o.kind == OpKind::kGemm ? o.M.at(vars) : o.M.at(vars), o.K,
                      o.kind == OpKind::kNorm ? o.K : o.N);
      const machine::Bound b = roof.bound(o, vars);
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
    std::printf("  %-16s %6s %10s %8s%s\n", "M x K -> N", "calls", "us/window", "GFLOP/s", int8 ? "  quantize_us" : "");
    for (const SessionProfile::Gemm& g : p.gemms) {
      const double per_call_ms = g.ms / g.calls;
      std::printf("  %4d x %4d -> %4d %6.1f %10.1f %8.1f", g.M, g.K, g.N, static_cast<double>(g.calls) / p.windows,
                  1e3 * g.ms / p.windows, 2.0 * g.M * g.K * g.N / (per_call_ms * 1e6));
      if (int8) {
        double q = 0;  // the shape's ops' quantization
        for (size_t i = 0; i < pl.ops.size(); ++i) {
          const plan::Op& o = pl.ops[i];
          if (o.kind == OpKind::kGemm && o.M.at(vars) == g.M && o.K == g.K && o.N == g.N) q += p.quant_ms[i];
        }
        std::printf(" %12.1f", 1e3 * q / p.windows);
      }
      std::printf("\n");
    }
  }
  print_model(model, nl);
  std::printf("isa      %s, precision %s, threads %d (spin %d us), runs %d\n", std::string(isa_name(cm->isa())).c_str(),
              precision_name(cm->precision()), threads, spin, runs);
  if (threads > 1) print_solo(timed_solo, runs, threads, adapt);
  std::printf("work     %.1f MFLOP per window\n", flops / 1e6);
  std::printf("window   median %.3f ms, p99 %.3f ms, min %.3f ms\n", med, tm.p99, tm.min);
  if (cfg.offline())
    std::printf("reuse    median %.3f ms with the previous window's labels (text encoder skipped)\n", reuse_med);
  std::printf("%s\n", summary_fields(tm, flops).c_str());
  return 0;
}

}  // namespace imutext::cli
