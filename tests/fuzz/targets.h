#pragma once
// The bodies of the libFuzzer targets (tests/fuzz/fuzz_*.cpp), as plain functions so
// the GoogleTest suite can replay tests/fuzz/regressions/<target>/* through the very
// same code (tests/model/io/test_corruption.cpp). Contract of every body: any input either
// works or throws imutext::Error; anything else (another exception, a crash, a
// sanitizer report, a violated invariant -> abort) is a finding. Each <target>_one
// (the libFuzzer entry, returns 0) wraps <target>_outcome, which says whether the
// input was accepted or refused and with which message (the first refusal when the
// body tries several things), so a kept regression input can state and check its
// expected outcome.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "model/drivers/stream.h"
#include "model/graph/plain_graph.h"
#include "model/graph/session.h"
#include "model/io/config.h"
#include "model/io/params.h"
#include "model/io/recording.h"
#include "model/io/safetensors.h"
#include "model/text/bank.h"
#include "model/text/text.h"
#include "model/text/tokenizer.h"

#ifndef IMUTEXT_WEIGHTS_DIR
#error "IMUTEXT_WEIGHTS_DIR must point at weights/"
#endif

namespace imutext::fuzz {

// What a body did with one input: accepted, or refused with imutext::Error `error`.
struct Outcome {
  bool accepted = true;
  std::string error;
  void refuse(const Error& e) {
    if (accepted) accepted = false, error = e.what();
  }
};

[[noreturn]] inline void finding(const std::string& what) {
  std::fprintf(stderr, "FUZZ FINDING: %s\n", what.c_str());
  std::abort();
}

inline std::span<const std::byte> as_bytes(const uint8_t* d, size_t n) {
  return {reinterpret_cast<const std::byte*>(d), n};
}

// Touch every tensor through every accessor; a Model when the file is one.
inline void exercise_file(const SafeTensors& f, bool run_model) {
  for (const auto& name : f.names()) {
    const TensorInfo& t = f.info(name);
    const auto raw = f.raw(name);
    if (raw.size() != t.end - t.begin) finding("raw size differs from data_offsets");
    volatile std::byte sink{};
    if (!raw.empty()) sink = raw.back();  // ASan checks the bound
    (void)sink;
    try {
      const auto v = f.to_f32(name);
      if (static_cast<int64_t>(v.size()) != t.numel()) finding("to_f32 size differs from numel");
    } catch (const Error&) {
    }
    try {
      (void)f.to_i32(name);
    } catch (const Error&) {
    }
  }
  for (const auto& [k, v] : f.metadata()) (void)f.metadata_value(k);
  if (!run_model) return;
  const Model m = Model::from_file(f);  // format, config, bind (throws Error)
  const auto cm = CompiledModel::compile(m);
  if (m.config.offline()) return;  // labels would need a bank: the bind is the target
  Session s(cm, {.threads = 1});
  std::vector<float> imu(static_cast<size_t>(m.config.frames) * 72, 0.f);
  for (size_t t = 0; t < imu.size() / 72; ++t)
    for (int k = 0; k < 6; ++k) imu[t * 72 + k * 12 + 3] = imu[t * 72 + k * 12 + 7] = imu[t * 72 + k * 12 + 11] = 1.f;
  (void)s.run(imu.data());  // weights may hold NaN/Inf now: outputs may too, no crash
}

// fuzz_safetensors: SafeTensors::from_bytes, every accessor, Model::from_file
// (format, Config::from_json, Params::bind, CLIP digest), compile and one window.
inline Outcome safetensors_outcome(const uint8_t* d, size_t n) {
  Outcome o;
  try {
    const SafeTensors f = SafeTensors::from_bytes(as_bytes(d, n), "fuzz.safetensors");
    exercise_file(f, /*run_model=*/true);
  } catch (const Error& e) {
    o.refuse(e);
  }
  return o;
}
inline int safetensors_one(const uint8_t* d, size_t n) {
  (void)safetensors_outcome(d, n);
  return 0;
}

// fuzz_config: Config::from_json on arbitrary text; an accepted config round-trips
// through to_json and its SPEC §9 tensor list can be built (the limits bound it).
inline Outcome config_outcome(const uint8_t* d, size_t n) {
  const std::string_view text(reinterpret_cast<const char*>(d), n);
  Outcome o;
  Config c;
  try {
    c = Config::from_json(text, "fuzz");
  } catch (const Error& e) {
    o.refuse(e);
    return o;
  }
  Config back;
  try {
    back = Config::from_json(c.to_json(), "fuzz(roundtrip)");
  } catch (const Error& e) {
    finding(std::string("accepted config does not round-trip: ") + e.what());
  }
  if (back.to_json() != c.to_json()) finding("to_json(from_json(to_json(c))) != to_json(c)");
  const auto specs = expected_params(c, c.offline());
  if (specs.empty()) finding("accepted config expects no tensors");
  try {  // the fast engine's own bounds: an Error or nothing
    check_fast_engine_limits(c, "fuzz");
  } catch (const Error& e) {
    o.refuse(e);
  }
  return o;
}
inline int config_one(const uint8_t* d, size_t n) {
  (void)config_outcome(d, n);
  return 0;
}

// fuzz_labels: parse_labels_json (the --labels file: list or BABEL form) on arbitrary
// text. Every label returned has a text, group 0 or 1, a span with 0 <= start < end
// when it has one (always for frame labels), and `context` tokens or none.
inline Outcome labels_outcome(const uint8_t* d, size_t n) {
  const std::string_view text(reinterpret_cast<const char*>(d), n);
  constexpr int kContext = 77;
  std::vector<std::string> warnings;
  std::vector<SequenceLabel> labels;
  Outcome o;
  try {
    labels = parse_labels_json(text, "fuzz.labels.json", &warnings, kContext);
  } catch (const Error& e) {
    o.refuse(e);
    return o;
  }
  for (const SequenceLabel& l : labels) {
    if (l.text.empty() && l.tokens.empty()) finding("labels: a label with neither text nor tokens");
    if (l.group != 0 && l.group != 1) finding("labels: group not 0 or 1");
    if (l.group == 1 && !l.has_span) finding("labels: a frame label without a span");
    if (l.has_span && !(0 <= l.start && l.start < l.end)) finding("labels: span not 0 <= start < end");
    if (!l.tokens.empty() && l.tokens.size() != static_cast<size_t>(kContext)) finding("labels: tokens not padded");
  }
  return o;
}
inline int labels_one(const uint8_t* d, size_t n) {
  (void)labels_outcome(d, n);
  return 0;
}

// fuzz_recording: parse_recording_csv, the CSV recording reader (run and eval inputs).
inline Outcome recording_outcome(const uint8_t* d, size_t n) {
  const std::string_view text(reinterpret_cast<const char*>(d), n);
  Outcome o;
  Recording r;
  try {
    r = parse_recording_csv(text, "fuzz.csv");
  } catch (const Error& e) {
    o.refuse(e);
    return o;
  }
  if (r.frames < 1 || r.raw.size() != static_cast<size_t>(r.frames) * 72)
    finding("recording: frames and data disagree");
  for (int64_t k = 0; k < r.frames * 6; ++k) {
    const float* x = r.raw.data() + k * 12;
    for (int i = 0; i < 12; ++i)
      if (!std::isfinite(x[i])) finding("recording: an accepted value is not finite");
    double worst = 0, det = 0;
    if (!rotation_ok(x + 3, worst, det)) finding("recording: an accepted rotation is not one");
  }
  return o;
}
inline int recording_one(const uint8_t* d, size_t n) {
  (void)recording_outcome(d, n);
  return 0;
}

// fuzz_bank: LabelBank::from_file against the tiny offline model.
inline const Model& bank_model() {
  static const Model m = Model::load(std::string(IMUTEXT_WEIGHTS_DIR) + "/tiny_offline_stress.safetensors");
  return m;
}
inline Outcome bank_outcome(const uint8_t* d, size_t n) {
  const Model& m = bank_model();
  Outcome o;
  try {
    const SafeTensors f = SafeTensors::from_bytes(as_bytes(d, n), "fuzz.bank.safetensors");
    const LabelBank b = LabelBank::from_file(f, m);
    for (const auto& label : b.labels()) {
      const auto row = b.find(label);
      if (row.size() != static_cast<size_t>(m.config.text->width)) finding("bank row has the wrong width");
      volatile float sink = row.back();
      (void)sink;
    }
  } catch (const Error& e) {
    o.refuse(e);
  }
  return o;
}
inline int bank_one(const uint8_t* d, size_t n) {
  (void)bank_outcome(d, n);
  return 0;
}

// fuzz_session: one window of arbitrary floats for the tiny online stress model.
// Byte 0 picks a mode: raw little-endian floats (any bit pattern: NaN, Inf, subnormal,
// 1e38), or bytes scaled into [-s, s] for s from 1 to 1e30 (huge but finite), with
// non-orthonormal rotations either way. The window goes to Session::run (fast graph,
// 1 thread; every 4th input also 2 threads), every 8th input to run_window_plain too,
// and every 16th input's first 12 frames to a Stream (its validation refuses bad
// ones). Returned outputs are always finite; finite inputs bounded by 1e3 are always
// accepted; larger ones may be refused only for overflowing outputs.
struct SessionFixture {
  Model model = Model::load(std::string(IMUTEXT_WEIGHTS_DIR) + "/tiny_online_stress.safetensors");
  std::shared_ptr<const CompiledModel> cm = CompiledModel::compile(model);
  Session one{cm, {.threads = 1}};
  Session two{cm, {.threads = 2}};
};
inline SessionFixture& session_fixture() {
  static SessionFixture f;
  return f;
}
inline bool all_finite(const std::vector<float>& v) {
  for (float x : v)
    if (!std::isfinite(x)) return false;
  return true;
}
// A finite window may be refused only for outputs overflowing float
// (check_window_outputs), and only when some reading is beyond ±1e3.
inline bool overflow_allowed(const Error& e, bool moderate_input) {
  return !moderate_input && std::string_view(e.what()).find("output '") != std::string_view::npos;
}
inline Outcome session_outcome(const uint8_t* d, size_t n) {
  Outcome o;
  if (n < 1) return o;
  SessionFixture& fx = session_fixture();
  const int T = fx.model.config.frames;
  const size_t N = static_cast<size_t>(T) * 72;
  const uint8_t mode = d[0];
  ++d, --n;
  std::vector<float> imu(N, 0.f);
  if (mode < 128) {
    // Raw floats, the input repeated to fill the window.
    const size_t nf = n / 4;
    for (size_t i = 0; i < N && nf; ++i) std::memcpy(&imu[i], d + (i % nf) * 4, 4);
  } else {
    static const float kScale[] = {1.f, 10.f, 1e3f, 1e6f, 1e12f, 1e20f, 1e30f, 3e38f};
    const float s = kScale[mode & 7];
    for (size_t i = 0; i < N && n; ++i) imu[i] = (static_cast<float>(d[i % n]) - 127.5f) / 127.5f * s;
  }
  bool finite = true, moderate = true;
  for (float x : imu) finite &= std::isfinite(x), moderate &= std::fabs(x) <= 1e3f;
  const bool check = finite && moderate;
  // Every input on 1 thread; every 4th also on 2 (the thread team), so the 60 s budget is
  // spent mostly on inputs rather than on thread wake-ups under ASan.
  for (Session* s : {&fx.one, &fx.two}) {
    if (s == &fx.two && mode % 4 != 2) continue;
    try {
      const WindowOutputs& o = s->run(imu.data());
      if (!finite) finding("Session::run accepted a non-finite window");
      if (!all_finite(o.head_out) || !all_finite(o.sigma) || !all_finite(o.rotmat))
        finding("Session::run returned non-finite outputs");
    } catch (const Error& e) {
      if (finite && !overflow_allowed(e, check)) finding("Session::run refused a finite window");
      o.refuse(e);
    }
  }
  if (mode % 8 == 0) {
    try {
      const WindowOutputs o = run_window_plain(fx.model, imu.data(), nullptr);
      if (!finite) finding("run_window_plain accepted a non-finite window");
      if (!all_finite(o.head_out) || !all_finite(o.sigma) || !all_finite(o.rotmat))
        finding("run_window_plain returned non-finite outputs");
    } catch (const Error& e) {
      if (finite && !overflow_allowed(e, check)) finding("run_window_plain refused a finite window");
      o.refuse(e);
    }
  }
  if (mode % 16 == 1) {  // Stream::push: each frame validated (finite, orthonormal)
    Stream st(fx.cm, {.threads = 1, .on_pose = [](const StreamPose&) {}});
    for (int t = 0; t < std::min(T, 12); ++t) {
      try {
        st.push(imu.data() + static_cast<size_t>(t) * 72);
      } catch (const Error& e) {
        o.refuse(e);
      }
    }
    try {
      st.finish();
    } catch (const Error& e) {
      o.refuse(e);
    }
  }
  return o;
}
inline int session_one(const uint8_t* d, size_t n) {
  (void)session_outcome(d, n);
  return 0;
}

// fuzz_tokenizer: CLIP's vocabulary (shared/data/clip) when present, else a small
// merges list. Byte 0 picks: encode; tokenize (77, error on overflow); tokenize with
// truncate; the cleaning pieces; or the input as a merges file (a hostile vocabulary).
// Invariants: tokenize gives `context` ids, SOT first, one EOT, ids < vocab.
inline const ClipTokenizer& fuzz_tokenizer() {
  static const ClipTokenizer tok = [] {
#ifdef IMUTEXT_SHARED_DIR
    const std::string gz = std::string(IMUTEXT_SHARED_DIR) + "/data/clip/bpe_simple_vocab_16e6.txt.gz";
    if (FILE* f = std::fopen(gz.c_str(), "rb")) {
      std::fclose(f);
      return ClipTokenizer::from_gz(gz);
    }
#endif
    return ClipTokenizer::from_merges("#version\nw a\nl k</w>\nwa lk</w>\nr u\nru n</w>\nt h\nth e</w>\n");
  }();
  return tok;
}
inline Outcome tokenizer_outcome(const uint8_t* d, size_t n) {
  Outcome o;
  if (n < 1) return o;
  const int mode = d[0] % 5;
  const std::string_view text(reinterpret_cast<const char*>(d + 1), n - 1);
  try {
    if (mode == 4) {
      const ClipTokenizer t = ClipTokenizer::from_merges(text);
      const auto ids = t.tokenize("a b", 16, true);
      if (ids.size() != 16) finding("tokenize on a fuzzed vocabulary: wrong length");
      return o;
    }
    const ClipTokenizer& tok = fuzz_tokenizer();
    if (mode == 0) {
      for (int32_t id : tok.encode(text))
        if (id < 0 || static_cast<size_t>(id) >= tok.vocab_size()) finding("encode: id out of the vocabulary");
    } else if (mode == 1 || mode == 2) {
      const auto ids = tok.tokenize(text, 77, mode == 2);
      if (ids.size() != 77 || ids[0] != tok.sot()) finding("tokenize: wrong length or no SOT");
      int eots = 0;
      for (int32_t id : ids) {
        if (id < 0 || static_cast<size_t>(id) >= tok.vocab_size()) finding("tokenize: id out of the vocabulary");
        eots += id == tok.eot();
      }
      if (eots < 1) finding("tokenize: no EOT");
    } else {
      const std::u32string u = clip_text::decode_utf8(text);
      if (clip_text::decode_utf8(clip_text::encode_utf8(u)) != u) finding("UTF-8 does not round-trip");
      (void)clip_text::whitespace_clean(clip_text::basic_clean(clip_text::html_unescape(u)));
    }
  } catch (const Error& e) {
    o.refuse(e);
  }
  return o;
}
inline int tokenizer_one(const uint8_t* d, size_t n) {
  (void)tokenizer_outcome(d, n);
  return 0;
}

}  // namespace imutext::fuzz
