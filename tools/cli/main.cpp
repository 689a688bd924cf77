// imutext command-line program: run, validate, info.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/drivers/golden.h"
#include "model/io/params.h"
#include "model/graph/plain_graph.h"
#include "model/drivers/preprocess.h"
#include "model/io/safetensors.h"
#include "model/drivers/sequence.h"
#include "model/graph/session.h"
#include "model/text/text.h"
#include "model/drivers/stream.h"
#include "tools/cli/bench_stream.h"

namespace {

using namespace imutext;

constexpr const char* kUsage = R"(usage:
  imutext run --weights W.safetensors --input IN.safetensors --output OUT.safetensors
              [--mode window|stream|offline] [--labels LABELS.json [--bank B] [--vocab V]] [--dump]
              [--reference REF.safetensors] [--engine fast|plain] [--threads N]
      IN holds `imu` [L,6,12] (normalised, SPEC §1) or `imu_raw` [L,6,12] (raw; normalised
      here), any L >= 1. Modes: window (L = T, one window; offline models read
      label_tokens [N,77] I32, label_group [N] I32, label_time [N] F32), stream (SPEC §8
      online streaming, online models), offline (SPEC §8 offline driver with §5 label
      selection and §7 smoothing; labels from IN: label_tokens, label_group and
      label_span [N,2] frames, -1 -1 = whole sequence, or from --labels: a JSON list of
      {"text", "group", "start"/"end" frames or "start_s"/"end_s" seconds, "tokens"}).
      Default: window when L = T, else stream (online) or offline (offline models).
      OUT holds the outputs of SPEC §9 with L frames (offline: also *_smoothed and
      sim [windows]); --dump adds every intermediate (window mode). --reference
      compares the outputs with a reference export.
  imutext tokenize --vocab bpe_simple_vocab_16e6.txt.gz [--truncate] TEXT…
      CLIP BPE ids of each TEXT, one line each, SOT … EOT, unpadded. A text over the
      77-token context is an error unless --truncate (then it ends with EOT, as CLIP).
  imutext bank build --weights W.safetensors --labels labels.txt --output bank.safetensors [--vocab V]
      A SPEC §5 label bank: one label per line through the tokenizer and the CLIP tower.
  imutext validate --weights W.safetensors --golden G.safetensors [--engine fast|plain] [--threads N]
      Runs the golden's inputs (on the optimised graph, or the plain engine) and prints, per tensor, shape, max abs error and relative
      error max|a-b|/max|ref|; exits 1 when any exceeds the SPEC §9 tolerance.
  imutext info --weights W.safetensors
      Prints the configuration, parameter count, packed and arena bytes.
  imutext bench --weights W.safetensors [--threads N] [--runs R] [--labels K] [--profile]
      Times the planned window graph in-process on a fixed input (offline models: K
      bank-style labels, default 8) and prints median and p99 ms per window; the last
      line is `median_ms=<x> p99_ms=<y> gflops=<z>`. --profile adds a per-op-kind
      breakdown (GEMM, attention, layernorm, element-wise, barrier wait) and the GEMM
      time per shape M x K -> N with its in-graph GFLOP/s.
  imutext bench --stream --weights W.safetensors [--threads N] [--hops H] [--realtime S]
      SPEC §8 streaming of a synthetic 60 Hz sequence (online models): per-hop latency
      (median, p99, max over H hops, default 10000, frames pushed back to back) and
      process CPU time per second of input, back to back and paced in real time for
      S seconds (default 10; 0 skips).
)";

struct Args {
  std::string cmd;
  std::map<std::string, std::string> opt;
  std::vector<std::string> pos;  // positional arguments (tokenize TEXT…, bank build)
  bool has(const std::string& k) const { return opt.count(k) != 0; }
  const std::string& need(const std::string& k) const {
    auto it = opt.find(k);
    if (it == opt.end()) throw Error("missing option --" + k + "\n" + kUsage);
    return it->second;
  }
};

Args parse(int argc, char** argv) {
  if (argc < 2) throw Error(std::string("no command given\n") + kUsage);
  Args a;
  a.cmd = argv[1];
  static const char* kFlags[] = {"dump", "profile", "stream", "truncate"};
  static const char* kValued[] = {"weights", "input", "output", "golden", "reference",
                                  "threads", "runs", "labels", "engine", "mode", "hops", "realtime", "bank", "vocab"};
  for (int i = 2; i < argc; ++i) {
    std::string s = argv[i];
    if (s.rfind("--", 0) != 0) {  // positional: `tokenize` texts, `bank build`
      a.pos.push_back(s);
      continue;
    }
    s = s.substr(2);
    if (std::find(std::begin(kFlags), std::end(kFlags), s) != std::end(kFlags)) {
      a.opt[s] = "1";
    } else if (std::find(std::begin(kValued), std::end(kValued), s) != std::end(kValued)) {
      if (i + 1 >= argc) throw Error("option --" + s + " needs a value");
      a.opt[s] = argv[++i];
    } else {
      throw Error("unknown option --" + s + "\n" + kUsage);
    }
  }
  return a;
}

void print_diffs(const std::vector<TensorDiff>& diffs) {
  std::printf("%-36s %-16s %12s %12s %10s  %s\n", "tensor", "shape", "max_abs_err", "rel_err",
              "tol", "status");
  for (const auto& d : diffs)
    std::printf("%-36s %-16s %12.3e %12.3e %10.0e  %s\n", d.name.c_str(),
                shape_string(d.shape).c_str(), d.max_abs_err, d.rel_err, d.tolerance,
                d.problem.empty() ? (d.ok ? "ok" : "FAIL") : ("FAIL: " + d.problem).c_str());
}

int int_option(const Args& a, const std::string& k, int def, int lo, int hi) {
  if (!a.has(k)) return def;
  const std::string& v = a.opt.at(k);
  char* end = nullptr;
  const long x = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end || x < lo || x > hi)
    throw Error("--" + k + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                "], got '" + v + "'");
  return static_cast<int>(x);
}

int cmd_validate(const Args& a) {
  const Model model = Model::load(a.need("weights"));
  const SafeTensors golden = SafeTensors::open(a.need("golden"));
  const std::string engine = a.has("engine") ? a.opt.at("engine") : "fast";
  if (engine != "fast" && engine != "plain") throw Error("--engine must be fast or plain, got '" + engine + "'");
  const auto diffs = engine == "plain" ? validate_plain(model, golden)
                                       : validate_session(model, golden, int_option(a, "threads", 2, 1, 256));
  std::printf("engine: %s\n", engine == "plain" ? "plain (scalar references)" : "fast (planned graph, optimised kernels)");
  print_diffs(diffs);
  const auto bad = std::count_if(diffs.begin(), diffs.end(), [](const TensorDiff& d) { return !d.ok; });
  double worst = 0;
  for (const auto& d : diffs) worst = std::max(worst, d.rel_err);
  std::printf("%zu tensors, %ld above tolerance, worst rel_err %.3e\n", diffs.size(), static_cast<long>(bad), worst);
  return bad == 0 ? 0 : 1;
}

// imu or imu_raw as [L, 6, 12], normalised.
std::vector<float> read_imu(const SafeTensors& in, const Config& cfg, int64_t& L) {
  const bool raw = !in.has("imu") && in.has("imu_raw");
  const std::string name = raw ? "imu_raw" : "imu";
  if (!in.has(name)) throw Error(in.path() + ": needs a tensor 'imu' or 'imu_raw' [L,6,12]");
  const auto& info = in.info(name);
  if (info.shape.size() != 3 || info.shape[0] < 1 || info.shape[1] != 6 || info.shape[2] != 12)
    throw Error(in.path() + ": tensor '" + name + "' has shape " + shape_string(info.shape) +
                ", expected [L, 6, 12] with L >= 1");
  L = info.shape[0];
  std::vector<float> x = in.to_f32(name);
  // Finite values and orthonormal rotations (model/stream.h), naming frame and sensor.
  for (int64_t f = 0; f < L; ++f) check_frame(x.data() + f * 72, f, (in.path() + ": " + name).c_str());
  if (!raw) return x;
  std::vector<float> n(x.size());
  normalize_imu(x.data(), L, cfg.acc_scale, n.data());
  return n;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}


// Labels without tokens get CLIP features from --bank, else the tokenizer (--vocab) and
// the model's CLIP tower, through one LabelEncoder (cache: each text encoded once).
void resolve_label_features(const Model& model, const Args& a, std::vector<SequenceLabel>& labels, int threads) {
  std::vector<std::string> texts;
  std::vector<size_t> which;
  for (size_t i = 0; i < labels.size(); ++i)
    if (labels[i].tokens.empty() && labels[i].clip.empty()) texts.push_back(labels[i].text), which.push_back(i);
  if (texts.empty()) return;
  std::unique_ptr<LabelBank> bank;
  std::unique_ptr<ClipTokenizer> tok;
  if (a.has("bank")) bank = std::make_unique<LabelBank>(LabelBank::load(a.opt.at("bank"), model));
  if (a.has("vocab")) tok = std::make_unique<ClipTokenizer>(ClipTokenizer::from_gz(a.opt.at("vocab")));
  LabelEncoder enc(model, tok.get(), bank.get(), threads);
  const size_t w = model.config.text->width;
  std::vector<float> f(texts.size() * w);
  enc.encode(texts, f.data());
  for (size_t k = 0; k < which.size(); ++k) labels[which[k]].clip.assign(f.begin() + k * w, f.begin() + (k + 1) * w);
  std::printf("labels    %zu texts: %ld from the bank, %ld through the CLIP tower\n", texts.size(),
              static_cast<long>(enc.stats().bank_hits), static_cast<long>(enc.stats().tower_labels));
}

int cmd_run(const Args& a) {
  const Model model = Model::load(a.need("weights"));
  const Config& cfg = model.config;
  const SafeTensors in = SafeTensors::open(a.need("input"));
  const std::string out_path = a.need("output");
  const std::string engine = a.has("engine") ? a.opt.at("engine") : "fast";
  if (engine != "fast" && engine != "plain") throw Error("--engine must be fast or plain, got '" + engine + "'");
  int64_t L = 0;
  std::vector<float> imu = read_imu(in, cfg, L);
  // Mode: window when L = T, else stream (online) or offline (offline models).
  std::string mode = a.has("mode") ? a.opt.at("mode") : L == cfg.frames ? "window" : cfg.offline() ? "offline" : "stream";
  if (mode != "window" && mode != "stream" && mode != "offline")
    throw Error("--mode must be window, stream or offline, got '" + mode + "'");
  if (mode == "window" && L != cfg.frames)
    throw Error("--mode window needs exactly " + std::to_string(cfg.frames) + " frames; the input has " +
                std::to_string(L) + " (use --mode " + (cfg.offline() ? "offline" : "stream") + ")");
  if (mode == "stream" && cfg.offline())
    throw Error(model.path + ": --mode stream is for online models (SPEC §8); use --mode offline");
  if (mode == "offline" && !cfg.offline())
    throw Error(model.path + ": --mode offline needs an offline model (text + fusion); use --mode stream");
  if (a.has("dump") && mode != "window") throw Error("--dump is for --mode window");
  if (a.has("labels") && mode != "offline") throw Error("--labels is for --mode offline");
  // --dump needs the named intermediates, which only the plain engine traces.
  const bool plain = engine == "plain" || a.has("dump");
  const int threads = int_option(a, "threads", 2, 1, 256);
  std::shared_ptr<const CompiledModel> cm;
  std::unique_ptr<Session> session;
  if (!plain) {
    cm = CompiledModel::compile(model);
    session = std::make_unique<Session>(cm, SessionOptions{.threads = threads});
  }
  const auto run_window = [&](const float* win, const WindowLabels* lb, const TraceFn& trace) {
    return plain ? run_window_plain(model, win, lb, trace) : session->run(win, lb);
  };
  SafeTensorsWriter w;
  w.set_metadata("imutext.format", "1");
  std::vector<NamedTensor> outputs;
  int64_t windows = 0;
  std::vector<double> ms;

  if (mode == "window") {
    WindowLabels labels;
    if (cfg.offline()) labels = read_golden_inputs(model, in).labels;  // same input names as a golden
    std::vector<NamedTensor> dumped;
    TraceFn trace;
    if (a.has("dump"))
      trace = [&](const std::string& name, const float* data, std::vector<int64_t> shape) {
        int64_t n = 1;
        for (int64_t s : shape) n *= s;
        dumped.push_back({name, std::move(shape), std::vector<float>(data, data + n)});
      };
    const auto t0 = std::chrono::steady_clock::now();
    const WindowOutputs o = run_window(imu.data(), cfg.offline() ? &labels : nullptr, trace);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    windows = 1;
    outputs = window_output_tensors(cfg, o);
    for (auto& d : dumped) outputs.push_back(std::move(d));
  } else {
    SequenceOutputs s;
    if (mode == "stream") {
      s = run_stream(cfg, imu.data(), L, [&](const float* win) { return run_window(win, nullptr, {}); });
    } else {
      if (in.has("label_time") && !in.has("label_span"))
        throw Error(in.path() + ": --mode offline takes label spans (label_span [N,2] frames, -1 -1 = whole "
                    "sequence), not per-window label_time");
      std::vector<std::string> warnings;
      std::vector<SequenceLabel> labels = a.has("labels")
                                              ? read_labels_json(a.opt.at("labels"), &warnings, cfg.text->context)
                                              : read_sequence_labels(cfg, in);
      for (const auto& wmsg : warnings) std::fprintf(stderr, "imutext: warning: %s\n", wmsg.c_str());
      resolve_label_features(model, a, labels, threads);
      s = run_sequence(model, imu.data(), L, labels,
                       [&](const float* win, const WindowLabels& lb) { return run_window(win, &lb, {}); });
    }
    windows = s.windows;
    ms = s.window_ms;
    Config seq = cfg;
    seq.frames = static_cast<int>(L);
    // Offline: window_output_tensors smooths over the L stitched frames, as SPEC §7 asks.
    outputs = window_output_tensors(seq, {.sigma = s.sigma, .head_out = s.head_out, .rotmat = s.rotmat});
    if (mode == "offline") outputs.push_back({"sim", {static_cast<int64_t>(s.sim.size())}, s.sim});
  }
  for (const auto& t : outputs) w.add_f32(t.name, t.shape, t.data);
  w.write(out_path);

  std::printf("model     %s (%s)\n", model.path.c_str(), cfg.offline() ? "offline" : "online");
  std::printf("frames    %ld\n", static_cast<long>(L));
  std::printf("windows   %ld (%s)\n", static_cast<long>(windows), mode.c_str());
  std::printf("latency   %.3f ms per window (median; %s engine, %d thread%s)\n", median(ms),
              plain ? "plain" : "fast", plain ? 1 : threads, (plain ? 1 : threads) == 1 ? "" : "s");
  std::printf("output    %s\n", out_path.c_str());
  if (a.has("reference")) {
    const SafeTensors ref = SafeTensors::open(a.need("reference"));
    std::vector<TensorDiff> diffs;
    for (const auto& t : outputs) {
      if (!ref.has(t.name)) continue;
      const std::vector<float> r = ref.to_f32(t.name, t.shape);
      diffs.push_back(compare_tensor(t.name, t.shape, t.data.data(), r.data(), static_cast<int64_t>(r.size())));
    }
    if (diffs.empty()) throw Error(ref.path() + ": holds none of the output tensors");
    const auto worst = std::max_element(diffs.begin(), diffs.end(), [](const TensorDiff& x, const TensorDiff& y) {
      return x.rel_err < y.rel_err;
    });
    const bool ok = std::all_of(diffs.begin(), diffs.end(), [](const TensorDiff& d) { return d.ok; });
    std::printf("reference %s: %zu tensors, largest rel_err %.3e (%s), %s\n", ref.path().c_str(),
                diffs.size(), worst->rel_err, worst->name.c_str(), ok ? "within SPEC tolerance" : "ABOVE TOLERANCE");
    return ok ? 0 : 1;
  }
  return 0;
}

// A fixed, deterministic input window: small accelerations, rotations about one axis.
std::vector<float> bench_window(const Config& cfg) {
  std::vector<float> raw(static_cast<size_t>(cfg.frames) * 72), imu(raw.size());
  for (int t = 0; t < cfg.frames; ++t)
    for (int s = 0; s < 6; ++s) {
      float* f = raw.data() + t * 72 + s * 12;
      const float a = 0.02f * t + 0.3f * s, ca = std::cos(a), sa = std::sin(a);
      f[0] = std::sin(0.1f * t + s), f[1] = std::cos(0.07f * t), f[2] = 0.5f * std::sin(0.05f * t * s);
      const float R[9] = {ca, -sa, 0, sa, ca, 0, 0, 0, 1};
      std::copy_n(R, 9, f + 3);
    }
  normalize_imu(raw.data(), cfg.frames, cfg.acc_scale, imu.data());
  return imu;
}

int cmd_bench(const Args& a) {
  if (a.has("stream")) {  // SPEC §8 streaming: per-hop latency, CPU per second of input
    const Model model = Model::load(a.need("weights"));
    const int hops = int_option(a, "hops", 10000, 1, 100000000);
    const int rt = int_option(a, "realtime", 10, 0, 100000);
    return bench_stream(model, int_option(a, "threads", 1, 1, 256), hops, rt);
  }
  const Model model = Model::load(a.need("weights"));
  const Config& cfg = model.config;
  const int threads = int_option(a, "threads", 2, 1, 256);
  const int runs = int_option(a, "runs", 1000, 1, 10000000);
  const int nl = int_option(a, "labels", 8, 0, cfg.max_labels);
  const auto cm = CompiledModel::compile(model);
  Session s(cm, {.threads = threads});
  Session prof(cm, {.threads = threads, .profile = true});
  const std::vector<float> imu = bench_window(cfg);
  WindowLabels labels;
  if (cfg.offline()) {  // bank-style labels: fixed pseudo-random CLIP features
    labels.n = nl;
    labels.clip.resize(static_cast<size_t>(nl) * cfg.text->width);
    for (size_t i = 0; i < labels.clip.size(); ++i) labels.clip[i] = std::sin(0.37f * i);
    for (int i = 0; i < nl; ++i) labels.group.push_back(i % 2), labels.time.push_back(10.f * i);
  }
  const WindowLabels* lb = cfg.offline() ? &labels : nullptr;
  for (int i = 0; i < std::min(50, runs); ++i) s.run(imu.data(), lb);  // warm-up
  std::vector<double> ms(runs);
  for (int i = 0; i < runs; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    s.run(imu.data(), lb);
    ms[i] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
  std::sort(ms.begin(), ms.end());
  const double med = ms[ms.size() / 2], p99 = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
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
  std::printf("isa      %s, threads %d, runs %d\n", std::string(isa_name(cm->isa())).c_str(), threads, runs);
  std::printf("work     %.1f MFLOP per window\n", flops / 1e6);
  std::printf("window   median %.3f ms, p99 %.3f ms, min %.3f ms\n", med, p99, ms.front());
  std::printf("median_ms=%.4f p99_ms=%.4f gflops=%.1f\n", med, p99, flops / (med * 1e6));
  return 0;
}

int cmd_tokenize(const Args& a) {
  if (a.pos.empty()) throw Error(std::string("tokenize needs at least one TEXT\n") + kUsage);
  const ClipTokenizer tok = ClipTokenizer::from_gz(a.need("vocab"));
  for (const std::string& text : a.pos) {
    std::vector<int32_t> ids = tok.tokenize(text, 77, a.has("truncate"));  // throws when too long
    // SOT … EOT unpadded; the length comes from encode(): a text may hold a literal EOT.
    ids.resize(std::min<size_t>(77, tok.encode(text).size() + 2));
    for (size_t i = 0; i < ids.size(); ++i) std::printf(i ? " %d" : "%d", ids[i]);
    std::printf("\n");
  }
  return 0;
}

// imutext bank build: label texts (one per line) through the tokenizer and the CLIP
// tower into a SPEC §5 bank file, with the model's CLIP digest.
int cmd_bank(const Args& a) {
  if (a.pos.size() != 1 || a.pos[0] != "build") throw Error(std::string("usage: imutext bank build …\n") + kUsage);
  const Model model = Model::load(a.need("weights"));
  if (!model.config.offline()) throw Error(model.path + ": an online model has no text encoder, so no bank");
  const std::string vocab = a.has("vocab") ? a.opt.at("vocab") : "../shared/data/clip/bpe_simple_vocab_16e6.txt.gz";
  const ClipTokenizer tok = ClipTokenizer::from_gz(vocab);
  std::ifstream f(a.need("labels"));
  if (!f) throw Error(a.opt.at("labels") + ": cannot open the labels file");
  std::vector<std::string> texts;
  for (std::string line; std::getline(f, line);) {
    const size_t b = line.find_first_not_of(" \t\r"), e = line.find_last_not_of(" \t\r");
    if (b == std::string::npos) continue;
    const std::string t = line.substr(b, e - b + 1);
    if (std::find(texts.begin(), texts.end(), t) == texts.end()) texts.push_back(t);
  }
  if (texts.empty()) throw Error(a.opt.at("labels") + ": no labels");
  LabelEncoder enc(model, &tok, nullptr, int_option(a, "threads", 2, 1, 256), 0);
  const int w = model.config.text->width;
  std::vector<float> feats(texts.size() * static_cast<size_t>(w));
  enc.encode(texts, feats.data());
  SafeTensorsWriter out;
  out.add_f32("bank.features", {static_cast<int64_t>(texts.size()), w}, feats);
  out.set_metadata("imutext.format", "1");
  out.set_metadata("imutext.bank_labels", nlohmann::json(texts).dump());
  if (!model.clip_digest.empty()) out.set_metadata("imutext.clip_digest", model.clip_digest);
  out.write(a.need("output"));
  std::printf("wrote %s: bank.features [%zu, %d]\n", a.opt.at("output").c_str(), texts.size(), w);
  return 0;
}

int cmd_info(const Args& a) {
  const Model model = Model::load(a.need("weights"));
  const auto cm = CompiledModel::compile(model);
  const Session s(cm, {.threads = 1});
  std::printf("file        %s\n", model.path.c_str());
  std::printf("kind        %s\n", model.config.offline() ? "offline (text + fusion)" : "online");
  std::printf("parameters  %zu\n", model.params.count());
  std::printf("clip tower  %s\n", model.params.has_clip() ? "yes" : "no");
  std::printf("prepacked   %zu bytes (%s panels, tables)\n", cm->packed_bytes(), std::string(isa_name(cm->isa())).c_str());
  std::printf("arena       %zu bytes per session\n", s.arena_bytes());
  std::printf("work        %.1f MFLOP per window\n", cm->window_flops(8) / 1e6);
  std::printf("config      %s\n", model.config.to_json().c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Args a = parse(argc, argv);
    if (!a.pos.empty() && a.cmd != "tokenize" && a.cmd != "bank")
      throw Error("unexpected argument '" + a.pos[0] + "'\n" + kUsage);
    if (a.cmd == "run") return cmd_run(a);
    if (a.cmd == "validate") return cmd_validate(a);
    if (a.cmd == "info") return cmd_info(a);
    if (a.cmd == "bench") return cmd_bench(a);
    if (a.cmd == "tokenize") return cmd_tokenize(a);
    if (a.cmd == "bank") return cmd_bank(a);
    if (a.cmd == "--help" || a.cmd == "help" || a.cmd == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    throw Error("unknown command '" + a.cmd + "'\n" + kUsage);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "imutext: error: %s\n", e.what());
    return 2;
  }
}
