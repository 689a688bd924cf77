#include "model/graph/session.h"

#include <cstring>
#include <string>

#include "model/graph/clip.h"

namespace imutext {

std::shared_ptr<const CompiledModel> CompiledModel::compile(std::shared_ptr<const Model> model, CompileOptions opt) {
  if (!isa_supported(opt.isa))
    throw std::invalid_argument("imutext: this machine cannot run " + std::string(isa_name(opt.isa)) + " code");
  check_fast_engine_limits(model->config, model->path);
  std::shared_ptr<CompiledModel> cm(new CompiledModel());
  cm->model_ = std::move(model);
  WindowBuffers b;
  cm->plan_ = plan::build(&cm->model_->params, opt.isa, opt.precision, cm->packed_,
                          [&](plan::Builder& g) { build_window_graph(g, cm->model_->config, b); });
  cm->bufs_ = b;
  return cm;
}

std::shared_ptr<const CompiledModel> CompiledModel::compile(const Model& model, Isa isa, Precision precision) {
  // Non-owning: the caller keeps `model` alive (the aliasing constructor shares nothing).
  return compile(std::shared_ptr<const Model>(std::shared_ptr<const Model>(), &model), CompileOptions{isa, precision});
}

plan::Vars CompiledModel::vars(const Config& cfg, int n_labels) {
  plan::Vars v{};
  v[static_cast<int>(plan::Var::kFrames)] = cfg.frames;
  v[static_cast<int>(plan::Var::kLabels)] = n_labels;
  v[static_cast<int>(plan::Var::kTextRows)] = n_labels + 1;
  return v;
}

double CompiledModel::window_flops(int n_labels) const { return plan_.flops(vars(config(), n_labels)); }

namespace {
plan::Plan shapes_only_window_plan(const Config& cfg) {
  AlignedFloats none;
  WindowBuffers b;
  return plan::build(nullptr, Isa::kScalar, Precision::kF32, none,
                     [&](plan::Builder& g) { build_window_graph(g, cfg, b); });
}
}  // namespace

std::vector<GemmShape> window_gemm_shapes(const Config& cfg, int n_labels) {
  return plan::gemm_shapes(shapes_only_window_plan(cfg), CompiledModel::vars(cfg, n_labels));
}

std::vector<plan::OpShape> window_op_shapes(const Config& cfg, plan::OpCode code, int n_labels) {
  return plan::op_shapes(shapes_only_window_plan(cfg), CompiledModel::vars(cfg, n_labels), code);
}

Session::Session(std::shared_ptr<const CompiledModel> cm, SessionOptions opt) : cm_(std::move(cm)), opt_(opt) {
  if (opt_.threads < 1) throw Error("session: threads must be >= 1, got " + std::to_string(opt_.threads));
  if (opt_.spin_us < 0) throw Error("session: spin_us must be >= 0, got " + std::to_string(opt_.spin_us));
  team_ = std::make_shared<team::Team>(opt_.threads, opt_.spin_us, opt_.adapt_threads);
  const plan::Plan& p = cm_->plan();
  if (opt_.profile) profile_.reset(p, opt_.threads);
  plan::plan_arena(p, arena_, run_);
  const Config& cfg = cm_->config();
  const size_t T = cfg.frames;
  if (cfg.offline() && cm_->model().params.has_clip() && opt_.clip_tower) {
    tower_ = std::make_unique<ClipTower>(cm_->model_ptr(), team_, cm_->isa(), cm_->precision());
    clip_.assign(static_cast<size_t>(cfg.max_labels) * cfg.text->width, 0.f);
  }
  if (cfg.offline() && opt_.reuse_text) {
    text_key_.clip.reserve(static_cast<size_t>(cfg.max_labels) * cfg.text->width);
    text_key_.time.reserve(cfg.max_labels);
    text_key_.group.reserve(cfg.max_labels);
  }
  out_.sigma.assign(T * cfg.imu_floats(), 0.f);
  out_.head_out.assign(T * cfg.head_out(), 0.f);
  out_.rotmat.assign(T * cfg.rotmat_floats(), 0.f);
  const WindowBuffers& b = cm_->buffers();
  run_.bufs[b.head] = out_.head_out.data();
  run_.bufs[b.sigma_out] = out_.sigma.data();
  run_.bufs[b.rotmat] = out_.rotmat.data();
  if (b.sim >= 0) run_.bufs[b.sim] = &out_.sim;
  out_.has_sim = cfg.offline();  // every offline window computes it (fusion.text_in)
}

Session::~Session() = default;
Session::Session(Session&&) noexcept = default;

const WindowOutputs& Session::run(const float* imu, const WindowLabels* labels) {
  const Config& cfg = cm_->config();
  // Input scan (T·72 floats, cheap next to the graph): a NaN or Inf reading would turn
  // every output it reaches into NaN, so the window is refused, naming frame and sensor.
  const std::string& source = cm_->model().path;
  check_window_inputs(cfg, imu, labels, source);
  const WindowBuffers& b = cm_->buffers();
  run_.bufs[b.imu] = const_cast<float*>(imu);  // read only: no op writes the input
  if (labels) {                                // read only; the groups are an int32 external (plan::Run)
    run_.bufs[b.label_time] = const_cast<float*>(labels->time.data());
    run_.bufs[b.label_group] = reinterpret_cast<float*>(const_cast<int32_t*>(labels->group.data()));
  }
  run_.vars = CompiledModel::vars(cfg, labels ? labels->n : 0);
  run_.tail_begin = run_.tail_end = 0;  // every row
  if (labels) {
    const float* clip = labels->clip.data();
    if (labels->clip.empty() && labels->n > 0) {  // a window may have no labels at all
      // Token ids only: the session's CLIP tower (optimised kernels, no allocation).
      if (!tower_)
        throw Error(source + (cm_->model().params.has_clip()
                                  ? ": labels given as tokens, but the session was made without its CLIP tower "
                                    "(SessionOptions::clip_tower); give bank features"
                                  : ": labels given as tokens, but the model has no CLIP tower; give bank features"));
      tower_->run(labels->tokens.data(), labels->n, clip_.data());
      clip = clip_.data();
    }
    run_.bufs[b.clip] = const_cast<float*>(clip);
  }
  const plan::Plan& p = cm_->plan();
  const bool keyed = labels && cfg.offline() && opt_.reuse_text && !opt_.profile && !trace_;
  if (keyed && same_text(*labels, run_.bufs[b.clip])) {
    // M from the previous window is still in text_out (no other op writes it)
    plan::run_plan_ops(p, run_, 0, b.text_begin, *team_, nullptr, nullptr);
    plan::run_plan_ops(p, run_, b.text_end, p.ops.size(), *team_, nullptr, nullptr);
    ++text_reuses_;
  } else {
    text_key_.n = -1;  // text_out is being overwritten
    plan::run_plan(p, run_, *team_, opt_.profile ? &profile_ : nullptr, &trace_);
    if (keyed) {  // within the capacity reserved at construction (n ≤ max_labels, checked)
      const size_t n = labels->n, w = cfg.text->width;
      text_key_.clip.assign(run_.bufs[b.clip], run_.bufs[b.clip] + n * w);
      text_key_.time.assign(labels->time.begin(), labels->time.begin() + n);
      text_key_.group.assign(labels->group.begin(), labels->group.begin() + n);
      text_key_.n = labels->n;
    }
  }
  check_window_outputs(cfg, out_, source);
  return out_;
}

bool Session::same_text(const WindowLabels& lb, const float* clip) const {
  const size_t n = lb.n, w = cm_->config().text->width;
  return text_key_.n == lb.n &&
         (n == 0 || (std::memcmp(text_key_.time.data(), lb.time.data(), n * sizeof(float)) == 0 &&
                     std::memcmp(text_key_.group.data(), lb.group.data(), n * sizeof(int32_t)) == 0 &&
                     std::memcmp(text_key_.clip.data(), clip, n * w * sizeof(float)) == 0));
}

Session::SensorRows Session::window_rows() {
  const WindowBuffers& b = cm_->buffers();
  return {run_.bufs[b.sensor_out], run_.bufs[b.sigma]};
}

Session::SensorRows Session::encode_frames(const float* imu, int frames) {
  const Config& cfg = cm_->config();
  const std::string& source = cm_->model().path;
  if (cfg.offline()) throw Error(source + ": encode_frames is for online models (streaming, SPEC §8)");
  if (frames < 1 || frames > cfg.frames)
    throw Error("session: encode_frames needs 1 to " + std::to_string(cfg.frames) + " frames, got " +
                std::to_string(frames));
  check_window_finite(imu, frames, source);
  const WindowBuffers& b = cm_->buffers();
  run_.bufs[b.imu] = const_cast<float*>(imu);  // read only: no op writes the input
  run_.vars = CompiledModel::vars(cfg, 0);
  run_.vars[static_cast<int>(plan::Var::kFrames)] = frames;
  run_.tail_begin = run_.tail_end = 0;
  plan::run_plan_ops(cm_->plan(), run_, 0, b.sensor_ops, *team_, opt_.profile ? &profile_ : nullptr, &trace_);
  return window_rows();
}

const WindowOutputs& Session::run_encoded(int first, int count) {
  const Config& cfg = cm_->config();
  const std::string& source = cm_->model().path;
  if (cfg.offline()) throw Error(source + ": run_encoded is for online models (streaming, SPEC §8)");
  if (count < 0) first = 0, count = cfg.frames;
  if (first < 0 || count < 1 || first + count > cfg.frames)
    throw Error("session: run_encoded needs frames within [0, " + std::to_string(cfg.frames) + "), got " +
                std::to_string(first) + " + " + std::to_string(count));
  const plan::Plan& p = cm_->plan();
  run_.vars = CompiledModel::vars(cfg, 0);
  // The tail computes only the units holding the frames asked for (every row when
  // profiling or tracing, whose figures and traces are the whole window's).
  const int per = cfg.frames / p.units;
  const bool part = !opt_.profile && !trace_ && (first > 0 || count < cfg.frames);
  run_.tail_begin = part ? first / per : 0;
  run_.tail_end = part ? (first + count + per - 1) / per : 0;
  if (opt_.profile) ++profile_.windows;
  plan::run_plan_ops(p, run_, cm_->buffers().sensor_ops, p.ops.size(), *team_, opt_.profile ? &profile_ : nullptr,
                     &trace_);
  run_.tail_begin = run_.tail_end = 0;
  check_window_outputs(cfg, out_, source, first, count);
  return out_;
}

}  // namespace imutext
