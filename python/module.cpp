// The Python module `imutext` (pybind11): models, sessions (one window or a whole
// sequence with labels), streams, validation against a golden, the tokenizer, label
// banks and SMPL poses, with numpy arrays in and out. Inputs are read in place when
// they are float32/int32 C-contiguous arrays of the expected shape; anything else is
// refused with an exception naming the argument and the expected shape and dtype
// (no silent conversion). Library errors (imutext::Error) raise imutext.Error.
#include <atomic>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "model/api/imutext.h"
#include "model/drivers/exclusive.h"
#include "model/drivers/golden.h"
#include "model/drivers/preprocess.h"
#include "model/drivers/sequence.h"
#include "model/drivers/smpl.h"
#include "model/drivers/stream.h"
#include "model/graph/session.h"
#include "model/io/params.h"
#include "model/io/quote.h"
#include "model/text/bank.h"
#include "model/text/text.h"
#include "model/text/tokenizer.h"

namespace py = pybind11;
using namespace imutext;

namespace {

std::string shape_str(const std::vector<int64_t>& s) {
  std::string r = "[";
  for (size_t i = 0; i < s.size(); ++i) r += (i ? ", " : "") + (s[i] < 0 ? std::string("N") : std::to_string(s[i]));
  return r + "]";
}

// The data of `a` as T, when it is a C-contiguous array of dtype T whose shape matches
// `shape` (-1: any size >= 1 there). Raises TypeError / ValueError naming `arg`.
template <class T>
const T* array_arg(const py::handle& h, const char* arg, const std::vector<int64_t>& shape, const char* dtype,
                   std::vector<int64_t>* got = nullptr) {
  const std::string want = std::string(dtype) + " array of shape " + shape_str(shape);
  if (!py::isinstance<py::array>(h))
    throw py::type_error(std::string(arg) + ": expected a numpy " + want + ", got " +
                         std::string(py::str(py::type::of(h))));
  const auto a = py::reinterpret_borrow<py::array>(h);
  std::vector<int64_t> s(a.shape(), a.shape() + a.ndim());
  if (!a.dtype().is(py::dtype::of<T>()))
    throw py::type_error(std::string(arg) + ": expected a numpy " + want + ", got dtype " +
                         std::string(py::str(a.dtype())) + " (convert with .astype(np." + dtype + "))");
  bool ok = s.size() == shape.size();
  for (size_t i = 0; ok && i < s.size(); ++i) ok = shape[i] < 0 ? s[i] >= 1 : s[i] == shape[i];
  if (!ok) throw py::value_error(std::string(arg) + ": expected a numpy " + want + ", got shape " + shape_str(s));
  if (!(a.flags() & py::array::c_style))
    throw py::value_error(std::string(arg) + ": expected a C-contiguous " + want +
                          " (use np.ascontiguousarray); this one is strided");
  if (got) *got = s;
  return static_cast<const T*>(a.data());
}

const float* f32_arg(const py::handle& h, const char* arg, const std::vector<int64_t>& shape,
                     std::vector<int64_t>* got = nullptr) {
  return array_arg<float>(h, arg, shape, "float32", got);
}

template <class T>
py::array_t<T> to_numpy(const std::vector<int64_t>& shape, const T* data) {
  py::array_t<T> a(std::vector<py::ssize_t>(shape.begin(), shape.end()));
  std::copy_n(data, a.size(), a.mutable_data());
  return a;
}

py::dict tensors_dict(const std::vector<NamedTensor>& ts) {
  py::dict d;
  for (const auto& t : ts) d[py::str(t.name)] = to_numpy<float>(t.shape, t.data.data());
  return d;
}

// A model loaded and compiled once; sessions and streams share both.
struct PyModel {
  std::shared_ptr<const Model> model;
  std::shared_ptr<const CompiledModel> cm;
  const Config& cfg() const { return model->config; }
};

Isa isa_from(const std::optional<std::string>& name) {
  if (!name) return best_isa();
  const auto i = parse_isa(*name);
  if (!i) throw py::value_error(std::string("isa: expected ") + kIsaNames + ", got " + quote(*name));
  if (!isa_supported(*i)) throw py::value_error("isa: this machine cannot run " + *name + " code");  // a known name
  return *i;
}

// "fp32" | "bf16" (SPEC §10), else ValueError naming the argument.
Precision precision_from(const std::string& p) {
  try {
    return parse_precision(p, "precision");  // the CLI's parser (model/graph/plan.h)
  } catch (const Error& e) {
    throw py::value_error(e.what());
  }
}

// Offline window labels from a dict {"group": int32 [N], "time": float32 [N], and
// "tokens": int32 [N, context] or "clip": float32 [N, width]}.
WindowLabels window_labels(const Config& cfg, const py::dict& d) {
  WindowLabels lb;
  if (!d.contains("group") || !d.contains("time") || (d.contains("tokens") == d.contains("clip")))
    throw py::value_error(
        "labels: expected a dict with 'group' int32 [N], 'time' float32 [N] and either 'tokens' int32 [N, " +
        std::to_string(cfg.text->context) + "] or 'clip' float32 [N, " + std::to_string(cfg.text->width) + "]");
  std::vector<int64_t> gs;
  const int32_t* g = array_arg<int32_t>(d["group"], "labels['group']", {-1}, "int32", &gs);
  const int64_t n = gs[0];
  if (n > cfg.max_labels)
    throw py::value_error("labels: " + std::to_string(n) + " labels, the model takes at most " +
                          std::to_string(cfg.max_labels));
  const float* t = f32_arg(d["time"], "labels['time']", {n});
  lb.n = static_cast<int>(n);
  lb.group.assign(g, g + n);
  lb.time.assign(t, t + n);
  if (d.contains("tokens")) {
    const int32_t* k = array_arg<int32_t>(d["tokens"], "labels['tokens']", {n, cfg.text->context}, "int32");
    lb.tokens.assign(k, k + n * cfg.text->context);
  } else {
    const float* c = f32_arg(d["clip"], "labels['clip']", {n, cfg.text->width});
    lb.clip.assign(c, c + n * cfg.text->width);
  }
  return lb;
}

// imu [L, 6, 12] (normalised, or raw readings normalised here per SPEC §1 into
// `storage`), validated; normalised input is read in place.
const float* sequence_imu(const Config& cfg, const py::handle& h, bool raw, int64_t& L, std::vector<float>& storage) {
  std::vector<int64_t> s;
  const float* x = f32_arg(h, raw ? "imu_raw" : "imu", {-1, 6, 12}, &s);
  L = s[0];
  check_sequence_length(cfg, L, raw ? "imu_raw" : "imu");
  for (int64_t f = 0; f < L; ++f) check_frame(x + f * cfg.imu_floats(), f, raw ? "imu_raw" : "imu");
  if (!raw) return x;
  storage.resize(static_cast<size_t>(L) * cfg.imu_floats());
  normalize_imu(x, L, cfg.acc_scale, storage.data());
  return storage.data();
}

struct PyTokenizer {
  std::shared_ptr<const ClipTokenizer> tok;
  py::array_t<int32_t> tokenize(const std::vector<std::string>& texts, int context, bool truncate) const {
    if (context < 1) throw py::value_error("context: expected >= 1");
    py::array_t<int32_t> a({static_cast<py::ssize_t>(texts.size()), static_cast<py::ssize_t>(context)});
    for (size_t i = 0; i < texts.size(); ++i) {
      const auto ids = tok->tokenize(texts[i], context, truncate);
      std::copy(ids.begin(), ids.end(), a.mutable_data() + i * context);
    }
    return a;
  }
};

struct PyBank {
  std::shared_ptr<const LabelBank> bank;
  std::shared_ptr<const Model> model;
};

void check_spin(int spin_us) {
  if (spin_us < 0 || spin_us > team::kMaxSpinUs)
    throw py::value_error("spin_us: expected 0.." + std::to_string(team::kMaxSpinUs) + " (microseconds)");
}

class PySession {
 public:
  PySession(const PyModel& m, int threads, const std::string& precision, int spin_us, bool adapt_threads,
            bool clip_tower, bool reuse_text)
      : m_(m) {
    const Precision p = precision_from(precision);
    if (threads < 1 || threads > 256) throw py::value_error("threads: expected 1..256");
    check_spin(spin_us);
    // The model is compiled for fp32 at load; bf16 compiles its own plan (same ISA).
    std::shared_ptr<const CompiledModel> cm = m.cm;
    if (p != m.cm->precision()) {
      try {
        cm = CompiledModel::compile(m.model, {.isa = m.cm->isa(), .precision = p});
      } catch (const std::invalid_argument& e) {  // e.g. a K past the bf16 GEMM's limit
        throw py::value_error(std::string("precision: ") + e.what());
      }
    }
    s_ = std::make_unique<Session>(cm, SessionOptions{.threads = threads,
                                                      .spin_us = spin_us,
                                                      .adapt_threads = adapt_threads,
                                                      .clip_tower = clip_tower,
                                                      .reuse_text = reuse_text});
  }

  py::dict run(const py::handle& imu, const std::optional<py::dict>& labels) {
    const ExclusiveCall hold(busy_);
    if (!hold.held()) throw Error(busy_message("Session.run", "Session"));
    const Config& c = m_.cfg();
    const float* x = f32_arg(imu, "imu", {c.frames, 6, 12});
    WindowLabels lb;
    if (labels) {
      if (!c.offline()) throw py::value_error("labels: " + m_.model->path + " is an online model (no labels)");
      lb = window_labels(c, *labels);
    }
    std::vector<NamedTensor> ts;
    {
      py::gil_scoped_release nogil;
      ts = window_output_tensors(c, s_->run(x, labels ? &lb : nullptr));
    }
    return tensors_dict(ts);
  }

  // A whole sequence: SPEC §8 streaming (online models) or the offline driver with §5
  // label selection and §7 smoothing. labels: a list of dicts as the --labels JSON file
  // (text, group, start/end frames or start_s/end_s seconds, tokens).
  py::dict run_sequence(const py::handle& imu, bool raw, const py::object& labels, const PyBank* bank,
                        const PyTokenizer* tokenizer) {
    const ExclusiveCall hold(busy_);
    if (!hold.held()) throw Error(busy_message("Session.run_sequence", "Session"));
    const Config& c = m_.cfg();
    int64_t L = 0;
    std::vector<float> storage;
    const float* x = sequence_imu(c, imu, raw, L, storage);
    std::vector<SequenceLabel> lbs;
    if (!labels.is_none()) {
      if (!c.offline()) throw py::value_error("labels: " + m_.model->path + " is an online model (no labels)");
      const std::string json = py::module_::import("json").attr("dumps")(labels).cast<std::string>();
      std::vector<std::string> warnings;
      lbs = parse_labels_json(json, "labels", &warnings, c.text->context);
      for (auto& w : spans_outside(lbs, L)) warnings.push_back(std::move(w));
      for (const auto& w : warnings) PyErr_WarnEx(PyExc_UserWarning, w.c_str(), 1);
      resolve_label_texts(*m_.model, lbs, tokenizer ? tokenizer->tok.get() : nullptr, bank ? bank->bank.get() : nullptr,
                          s_->threads());
    }
    SequenceOutputs s;
    {
      py::gil_scoped_release nogil;
      s = c.offline() ? imutext::run_sequence(*s_, x, L, lbs) : run_stream(*s_, x, L);
    }
    py::dict d = tensors_dict(sequence_output_tensors(c, s));
    // The pelvis sensor's rotation, as the CLI's file has it (SPEC §1 keeps R_root).
    std::vector<float> root(static_cast<size_t>(L) * 9);
    for (int64_t f = 0; f < L; ++f) std::copy_n(x + f * c.imu_floats() + 3, 9, root.data() + f * 9);
    d["root_rotmat"] = to_numpy<float>({L, 3, 3}, root.data());
    return d;
  }

 private:
  PyModel m_;
  std::unique_ptr<Session> s_;
  std::atomic<bool> busy_{false};  // one call at a time (the GIL is released while it runs)
};

// SPEC §8 streaming; push() returns the poses the frames completed.
class PyStream {
 public:
  PyStream(const PyModel& m, int threads, int spin_us, bool adapt_threads) : m_(m) {
    if (m.cfg().offline()) throw py::value_error("model: streaming needs an online model (SPEC §8)");
    if (threads < 1 || threads > 256) throw py::value_error("threads: expected 1..256");
    check_spin(spin_us);
    StreamOptions o;
    o.threads = threads;
    o.spin_us = spin_us;
    o.adapt_threads = adapt_threads;
    o.on_pose = [this](const StreamPose& p) {
      const Config& c = m_.cfg();
      frame_.push_back(p.frame);
      head_.insert(head_.end(), p.head_out, p.head_out + c.head_out());
      rot_.insert(rot_.end(), p.rotmat, p.rotmat + c.rotmat_floats());
      sigma_.insert(sigma_.end(), p.sigma, p.sigma + c.sigma_floats());
    };
    s_ = std::make_unique<Stream>(m.cm, std::move(o));
  }

  // frames: [n, 6, 12] or [6, 12] float32, raw (default) or normalised readings.
  py::dict push(const py::handle& frames, bool normalized) {
    const ExclusiveCall hold(busy_);
    if (!hold.held()) throw Error(busy_message("Stream.push", "Stream"));
    const char* arg = normalized ? "frames (normalised)" : "frames (raw)";
    const auto a = py::isinstance<py::array>(frames) ? py::reinterpret_borrow<py::array>(frames) : py::array();
    std::vector<int64_t> s;
    const float* x = a && a.ndim() == 2 ? f32_arg(frames, arg, {6, 12}) : f32_arg(frames, arg, {-1, 6, 12}, &s);
    const int64_t n = s.empty() ? 1 : s[0];
    {
      py::gil_scoped_release nogil;
      for (int64_t f = 0; f < n; ++f)
        normalized ? s_->push_normalized(x + f * Config::imu_floats()) : s_->push(x + f * Config::imu_floats());
    }
    return take();
  }
  py::dict finish() {
    const ExclusiveCall hold(busy_);
    if (!hold.held()) throw Error(busy_message("Stream.finish", "Stream"));
    {
      py::gil_scoped_release nogil;
      s_->finish();
    }
    return take();
  }
  int64_t frames_in() const { return s_->frames_in(); }
  int64_t frames_out() const { return s_->frames_out(); }

 private:
  py::dict take() {
    const Config& c = m_.cfg();
    const int64_t k = static_cast<int64_t>(frame_.size());
    py::dict d;
    d["frame"] = to_numpy<int64_t>({k}, frame_.data());
    d["head.out"] = to_numpy<float>({k, c.head_out()}, head_.data());  // SPEC §9's name, as Session's
    d["rotmat"] = to_numpy<float>({k, c.num_joints(), 3, 3}, rot_.data());
    d["sigma"] = to_numpy<float>({k, c.sigma_floats()}, sigma_.data());
    frame_.clear(), head_.clear(), rot_.clear(), sigma_.clear();
    return d;
  }
  PyModel m_;
  std::unique_ptr<Stream> s_;
  std::atomic<bool> busy_{false};  // one call at a time (the GIL is released while it runs)
  std::vector<int64_t> frame_;
  std::vector<float> head_, rot_, sigma_;
};

py::dict smpl_pose(const PyModel& m, const py::handle& rotmat, const py::handle& root_rotmat,
                   const py::handle& root_vel, const py::handle& skeleton, const py::handle& start) {
  const Config& c = m.cfg();
  std::vector<int64_t> s;
  const float* r = f32_arg(rotmat, "rotmat", {-1, c.num_joints(), 3, 3}, &s);
  const int64_t L = s[0];
  const float* root = f32_arg(root_rotmat, "root_rotmat", {L, 3, 3});
  const float* v = f32_arg(root_vel, "root_vel", {L, 3});
  smpl::Skeleton k = smpl::kOffset;
  if (!skeleton.is_none()) {
    const float* o = f32_arg(skeleton, "skeleton", {smpl::kJoints, 3});
    for (int j = 0; j < smpl::kJoints; ++j)
      for (int i = 0; i < 3; ++i) k[j][i] = o[j * 3 + i];
  }
  double p0[3];
  if (!start.is_none()) {
    const float* p = f32_arg(start, "start", {3});
    for (int i = 0; i < 3; ++i) p0[i] = p[i];
  }
  const smpl::Motion mo = smpl::build_motion(c, r, root, v, L, k, start.is_none() ? nullptr : p0);
  py::dict d;
  d["pose"] = to_numpy<float>({L, smpl::kJoints, 3}, smpl::axis_angles(mo).data());
  d["trans"] = to_numpy<double>({L, 3}, mo.trans.data());
  d["joints"] = to_numpy<float>({L, smpl::kJoints, 3}, smpl::positions(mo).data());
  d["global_rotmat"] = to_numpy<double>({L, smpl::kJoints, 3, 3}, mo.global.data());
  return d;
}

}  // namespace

PYBIND11_MODULE(imutext, m) {
  m.doc() = "imutext: sparse-IMU motion reconstruction (SPEC.md), numpy in and out";
  m.attr("__version__") = imutext_version();  // model/api/imutext.h's, as `imutext --version`
  py::register_exception<Error>(m, "Error", PyExc_RuntimeError);

  py::class_<PyModel>(m, "Model")
      .def_static(
          "load",
          [](const std::string& path, std::optional<std::string> isa) {
            PyModel pm;
            pm.model = std::make_shared<const Model>(Model::load(path));
            pm.cm = CompiledModel::compile(pm.model, CompileOptions{.isa = isa_from(isa)});
            return pm;
          },
          py::arg("path"), py::arg("isa") = py::none(), "Loads a weights file (SPEC §9) and compiles it.")
      .def_property_readonly("path", [](const PyModel& p) { return p.model->path; })
      .def_property_readonly("frames", [](const PyModel& p) { return p.cfg().frames; })
      .def_property_readonly("offline", [](const PyModel& p) { return p.cfg().offline(); })
      .def_property_readonly("stream_hop", [](const PyModel& p) { return p.cfg().stream_hop; })
      .def_property_readonly("stream_emit", [](const PyModel& p) { return p.cfg().stream_emit; })
      .def_property_readonly("joints", [](const PyModel& p) { return p.cfg().joints; })
      .def_property_readonly("max_labels", [](const PyModel& p) { return p.cfg().max_labels; })
      .def_property_readonly("isa", [](const PyModel& p) { return std::string(isa_name(p.cm->isa())); })
      .def(
          "normalize",
          [](const PyModel& p, const py::handle& raw) {
            int64_t L = 0;
            std::vector<float> x;
            sequence_imu(p.cfg(), raw, true, L, x);
            return to_numpy<float>({L, 6, 12}, x.data());
          },
          py::arg("imu_raw"), "SPEC §1 root-frame normalisation of raw readings [L, 6, 12].")
      .def("smpl", &smpl_pose, py::arg("rotmat"), py::arg("root_rotmat"), py::arg("root_vel"),
           py::arg("skeleton") = py::none(), py::arg("start") = py::none(),
           "24-joint SMPL motion (as `imutext export`) in SPEC §7's world (y up): pose [L,24,3] axis-angle, "
           "trans [L,3], joints [L,24,3] world positions, global_rotmat [L,24,3,3]. skeleton [24,3]: rest "
           "offsets (default SMPL_OFFSETS, SMPL's mean body; a motion.py truth's `offsets`); start [3]: the "
           "pelvis position of frame 0 (default: its rest height over the origin, feet on the floor).");

  py::class_<PySession>(m, "Session",
                        "Runs windows and sequences of a Model. One thread at a time: a call while another "
                        "runs on the same Session raises RuntimeError (the GIL is released while it runs); "
                        "give each thread its own Session. A Model is shared freely.")
      .def(py::init<const PyModel&, int, const std::string&, int, bool, bool, bool>(), py::arg("model"),
           py::arg("threads") = 2, py::arg("precision") = "fp32", py::kw_only(),
           py::arg("spin_us") = team::kDefaultSpinUs, py::arg("adapt_threads") = true, py::arg("clip_tower") = true,
           py::arg("reuse_text") = true,
           "spin_us: a waiting thread spins this long, then sleeps (0: never spins); adapt_threads: run on "
           "all threads or the caller alone, whichever is faster; clip_tower: offline models with CLIP "
           "weights get their own tower (token labels), False: CLIP features only; reuse_text: a window "
           "whose labels equal the previous window's reuses its text encoding. Same bits either way.")
      .def("run", &PySession::run, py::arg("imu"), py::arg("labels") = py::none(),
           "One window: imu float32 [T, 6, 12] normalised; offline models take labels "
           "{'group', 'time', 'tokens' | 'clip'}. Returns the SPEC §9 outputs.")
      .def("run_sequence", &PySession::run_sequence, py::arg("imu"), py::kw_only(), py::arg("raw"),
           py::arg("labels") = py::none(), py::arg("bank") = nullptr, py::arg("tokenizer") = nullptr,
           "A sequence [L, 6, 12]: SPEC §8 streaming (online) or the offline driver with labels "
           "(a list of dicts as the --labels file) and smoothing. raw (required): True for sensor "
           "readings (SPEC §1 normalises them), False for normalised ones. Returns the outputs of "
           "`imutext run`'s file: sigma, head.out, rot6d, rotmat, pos, root_vel, root_rotmat (the "
           "pelvis sensor's rotation, for smpl()), offline also *_smoothed and sim.");

  py::class_<PyStream>(m, "Stream", "SPEC §8 streaming of an online Model. One thread at a time, as Session.")
      .def(py::init<const PyModel&, int, int, bool>(), py::arg("model"), py::arg("threads") = 1, py::kw_only(),
           py::arg("spin_us") = team::kDefaultSpinUs, py::arg("adapt_threads") = true,
           "spin_us, adapt_threads: as Session's (same bits either way).")
      .def("push", &PyStream::push, py::arg("frames"), py::arg("normalized") = false,
           "Raw frames [n, 6, 12] or [6, 12] (normalized=True: normalised ones); returns the poses "
           "emitted {'frame', 'head.out', 'rotmat', 'sigma'}.")
      .def("finish", &PyStream::finish, "Pads to the end; returns the remaining poses.")
      .def_property_readonly("frames_in", &PyStream::frames_in)
      .def_property_readonly("frames_out", &PyStream::frames_out);

  py::class_<PyTokenizer>(m, "Tokenizer")
      .def(py::init([](const std::string& vocab) {
             return PyTokenizer{std::make_shared<const ClipTokenizer>(ClipTokenizer::from_gz(vocab))};
           }),
           py::arg("vocab"))
      .def("encode", [](const PyTokenizer& t, const std::string& text) { return t.tok->encode(text); })
      .def("tokenize", &PyTokenizer::tokenize, py::arg("texts"), py::arg("context") = 77, py::arg("truncate") = false,
           "int32 [N, context]: SOT, BPE ids, EOT, zero padding.");
  m.def(
      "tokenize",
      [](const std::vector<std::string>& texts, const std::string& vocab, int context, bool truncate) {
        return PyTokenizer{std::make_shared<const ClipTokenizer>(ClipTokenizer::from_gz(vocab))}.tokenize(
            texts, context, truncate);
      },
      py::arg("texts"), py::arg("vocab"), py::arg("context") = 77, py::arg("truncate") = false);

  py::class_<PyBank>(m, "LabelBank")
      .def_static(
          "load",
          [](const std::string& path, const PyModel& model) {
            return PyBank{std::make_shared<const LabelBank>(LabelBank::load(path, *model.model)), model.model};
          },
          py::arg("path"), py::arg("model"))
      .def_property_readonly("labels", [](const PyBank& b) { return b.bank->labels(); })
      .def_property_readonly("width", [](const PyBank& b) { return b.bank->width(); })
      .def("__len__", [](const PyBank& b) { return b.bank->size(); })
      .def("find", [](const PyBank& b, const std::string& text) -> py::object {
        const auto f = b.bank->find(text);
        if (f.empty()) return py::none();
        return to_numpy<float>({static_cast<int64_t>(f.size())}, f.data());
      });
  m.def(
      "encode_labels",
      [](const PyModel& model, const std::vector<std::string>& texts, const PyBank* bank, const PyTokenizer* tok,
         int threads) {
        if (!model.cfg().offline()) throw py::value_error("model: an online model has no text encoder");
        LabelEncoder enc(*model.model, tok ? tok->tok.get() : nullptr, bank ? bank->bank.get() : nullptr, threads);
        const int w = model.cfg().text->width;
        std::vector<float> f(texts.size() * w);
        enc.encode(texts, f.data());
        return to_numpy<float>({static_cast<int64_t>(texts.size()), w}, f.data());
      },
      py::arg("model"), py::arg("texts"), py::arg("bank") = nullptr, py::arg("tokenizer") = nullptr,
      py::arg("threads") = 2, "CLIP features [N, width] of label texts: bank first, then tokenizer + CLIP tower.");

  m.def(
      "validate",
      [](const std::string& weights, const std::string& golden, const std::string& engine, int threads) {
        if (engine != "fast" && engine != "plain") throw py::value_error("engine: expected 'fast' or 'plain'");
        const Model model = Model::load(weights);
        const SafeTensors g = SafeTensors::open(golden);
        const auto diffs = engine == "plain" ? validate_plain(model, g) : validate_session(model, g, threads);
        py::list rows;
        for (const auto& d : diffs) {
          py::dict r;
          r["name"] = d.name;
          r["shape"] = d.shape;
          r["max_abs_err"] = d.max_abs_err;
          r["max_ref"] = d.max_ref;
          r["rel_err"] = d.rel_err;
          r["tolerance"] = d.tolerance;
          r["ok"] = d.ok;
          r["problem"] = d.problem;
          rows.append(r);
        }
        return rows;
      },
      py::arg("weights"), py::arg("golden"), py::arg("engine") = "fast", py::arg("threads") = 2,
      "Runs a golden's inputs and compares every tensor: one dict per tensor.");

  m.attr("SMPL_PARENTS") = std::vector<int>(smpl::kParent.begin(), smpl::kParent.end());
  std::vector<std::vector<double>> offsets;
  for (const auto& o : smpl::kOffset) offsets.push_back({o[0], o[1], o[2]});
  m.attr("SMPL_OFFSETS") = offsets;
  m.attr("SMPL_JOINT_NAMES") = std::vector<std::string>(smpl::kName.begin(), smpl::kName.end());
}
