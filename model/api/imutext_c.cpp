// The C API of model/api/imutext.h over Model, Session and Stream.
#include <cstring>
#include <memory>
#include <new>
#include <string>

#include "model/api/imutext.h"
#include "model/drivers/preprocess.h"
#include "model/drivers/stream.h"
#include "model/graph/session.h"

namespace {
using namespace imutext;

thread_local std::string g_error;

struct Loaded {  // the Model must stay at one address: CompiledModel refers to it
  Model model;
  std::shared_ptr<const CompiledModel> cm;
};

imutext_status fail(imutext_status s, const std::string& msg) {
  g_error = msg;
  return s;
}

template <class F>
imutext_status guard(F&& f) {
  try {
    return f();
  } catch (const QueueFull& e) {
    return fail(IMUTEXT_ERROR_QUEUE_FULL, e.what());
  } catch (const Error& e) {
    return fail(IMUTEXT_ERROR, e.what());
  } catch (const std::bad_alloc&) {
    return fail(IMUTEXT_ERROR_MEMORY, "out of memory");
  } catch (const std::invalid_argument& e) {  // compile: no kernels here for the ISA or precision asked
    return fail(IMUTEXT_ERROR, e.what());
  } catch (const std::exception& e) {
    return fail(IMUTEXT_ERROR_INTERNAL, std::string("internal error: ") + e.what());
  } catch (...) {
    return fail(IMUTEXT_ERROR_INTERNAL, "internal error: unknown exception");
  }
}

#define IMUTEXT_NEED(p) \
  if (!(p)) return fail(IMUTEXT_ERROR_ARGUMENT, std::string(__func__) + ": " #p " is NULL")
}  // namespace

struct imutext_model {
  std::shared_ptr<Loaded> m;
};
struct imutext_session {
  std::shared_ptr<Loaded> m;
  std::unique_ptr<Session> s;
};
struct imutext_stream {
  std::shared_ptr<Loaded> m;
  std::unique_ptr<Stream> s;
  imutext_pose_fn fn = nullptr;
  void* user = nullptr;
};

extern "C" {

const char* imutext_last_error(void) { return g_error.c_str(); }

imutext_status imutext_model_load(const char* path, imutext_model** out) {
  return imutext_model_load_ex(path, nullptr, out);
}

imutext_status imutext_model_load_ex(const char* path, const imutext_model_options* opt, imutext_model** out) {
  IMUTEXT_NEED(path);
  IMUTEXT_NEED(out);
  *out = nullptr;
  const int precision = opt ? opt->precision : IMUTEXT_PRECISION_FP32;
  if (precision != IMUTEXT_PRECISION_FP32 && precision != IMUTEXT_PRECISION_BF16)
    return fail(IMUTEXT_ERROR_ARGUMENT,
                "imutext_model_load_ex: precision must be IMUTEXT_PRECISION_FP32 (0) or "
                "IMUTEXT_PRECISION_BF16 (1), got " +
                    std::to_string(precision));
  return guard([&] {
    auto l = std::make_shared<Loaded>(Loaded{Model::load(path), nullptr});
    l->cm = CompiledModel::compile(l->model, best_isa(),
                                   precision == IMUTEXT_PRECISION_BF16 ? Precision::kBf16 : Precision::kF32);
    *out = new imutext_model{std::move(l)};
    return IMUTEXT_OK;
  });
}

imutext_status imutext_model_info_get(const imutext_model* model, imutext_model_info* info) {
  IMUTEXT_NEED(model);
  IMUTEXT_NEED(info);
  const Config& c = model->m->model.config;
  *info = imutext_model_info{
      c.frames,
      c.offline() ? 1 : 0,
      c.stream_hop,
      c.stream_emit,
      c.head_out(),
      c.offline() ? c.text->width : 0,
      c.offline() ? c.text->context : 0,
      c.max_labels,
      model->m->cm->precision() == Precision::kBf16 ? IMUTEXT_PRECISION_BF16 : IMUTEXT_PRECISION_FP32};
  return IMUTEXT_OK;
}

imutext_status imutext_model_free(imutext_model* model) {
  delete model;
  return IMUTEXT_OK;
}

imutext_status imutext_normalize(const imutext_model* model, const float* raw, int64_t frames, float* out) {
  IMUTEXT_NEED(model);
  IMUTEXT_NEED(raw);
  IMUTEXT_NEED(out);
  if (frames < 1) return fail(IMUTEXT_ERROR_ARGUMENT, "imutext_normalize: frames must be >= 1");
  return guard([&] {
    for (int64_t f = 0; f < frames; ++f) check_frame(raw + f * 72, f, "raw imu");
    normalize_imu(raw, frames, model->m->model.config.acc_scale, out);
    return IMUTEXT_OK;
  });
}

imutext_status imutext_session_create(const imutext_model* model, int threads, imutext_session** out) {
  IMUTEXT_NEED(model);
  IMUTEXT_NEED(out);
  *out = nullptr;
  if (threads < 1 || threads > 256)
    return fail(IMUTEXT_ERROR_ARGUMENT, "imutext_session_create: threads must be 1..256");
  return guard([&] {
    *out = new imutext_session{model->m, std::make_unique<Session>(model->m->cm, SessionOptions{.threads = threads})};
    return IMUTEXT_OK;
  });
}

imutext_status imutext_session_run(imutext_session* s, const float* imu, const imutext_labels* labels,
                                   imutext_window_out* out) {
  IMUTEXT_NEED(s);
  IMUTEXT_NEED(imu);
  IMUTEXT_NEED(out);
  return guard([&] {
    const Config& c = s->m->model.config;
    for (int f = 0; f < c.frames; ++f) check_frame(imu + f * 72, f);
    WindowLabels lb;
    if (labels) {
      if (!c.offline()) throw Error("imutext_session_run: an online model takes no labels");
      if (labels->n < 0 || labels->n > c.max_labels)
        throw Error("imutext_session_run: labels n = " + std::to_string(labels->n) + ", expected 0.." +
                    std::to_string(c.max_labels));
      const size_t n = static_cast<size_t>(labels->n);
      if (n && (!labels->group || !labels->time || (!labels->clip && !labels->tokens)))
        throw Error("imutext_session_run: labels need group, time and clip or tokens");
      lb.n = labels->n;
      if (n) {
        if (labels->clip)
          lb.clip.assign(labels->clip, labels->clip + n * c.text->width);
        else
          lb.tokens.assign(labels->tokens, labels->tokens + n * c.text->context);
        lb.group.assign(labels->group, labels->group + n);
        lb.time.assign(labels->time, labels->time + n);
      }
    }
    const WindowOutputs& o = s->s->run(imu, labels ? &lb : nullptr);
    if (out->sigma) std::memcpy(out->sigma, o.sigma.data(), o.sigma.size() * sizeof(float));
    if (out->head_out) std::memcpy(out->head_out, o.head_out.data(), o.head_out.size() * sizeof(float));
    if (out->rotmat) std::memcpy(out->rotmat, o.rotmat.data(), o.rotmat.size() * sizeof(float));
    out->sim = o.has_sim ? o.sim : 0.f;
    return IMUTEXT_OK;
  });
}

imutext_status imutext_session_destroy(imutext_session* s) {
  delete s;
  return IMUTEXT_OK;
}

imutext_status imutext_stream_create(const imutext_model* model, const imutext_stream_options* opt,
                                     imutext_stream** out) {
  IMUTEXT_NEED(model);
  IMUTEXT_NEED(out);
  *out = nullptr;
  const imutext_stream_options o = opt ? *opt : imutext_stream_options{0, 0, nullptr, nullptr};
  if (o.threads < 0 || o.threads > 256 || o.queue_capacity < 0)
    return fail(IMUTEXT_ERROR_ARGUMENT, "imutext_stream_create: threads must be 0..256, queue_capacity >= 0");
  return guard([&] {
    auto st = std::make_unique<imutext_stream>();
    st->m = model->m;
    st->fn = o.on_pose;
    st->user = o.user;
    StreamOptions so;
    so.threads = o.threads ? o.threads : 1;
    so.queue_capacity = o.queue_capacity;
    if (o.on_pose) {
      imutext_stream* raw = st.get();
      so.on_pose = [raw](const StreamPose& p) {
        const imutext_pose cp{p.frame, p.head_out, p.rotmat, p.sigma};
        raw->fn(&cp, raw->user);
      };
    }
    st->s = std::make_unique<Stream>(model->m->cm, std::move(so));
    *out = st.release();
    return IMUTEXT_OK;
  });
}

imutext_status imutext_stream_push(imutext_stream* s, const float* raw) {
  IMUTEXT_NEED(s);
  IMUTEXT_NEED(raw);
  return guard([&] {
    s->s->push(raw);
    return IMUTEXT_OK;
  });
}

imutext_status imutext_stream_push_normalized(imutext_stream* s, const float* imu) {
  IMUTEXT_NEED(s);
  IMUTEXT_NEED(imu);
  return guard([&] {
    s->s->push_normalized(imu);
    return IMUTEXT_OK;
  });
}

imutext_status imutext_stream_finish(imutext_stream* s) {
  IMUTEXT_NEED(s);
  return guard([&] {
    s->s->finish();
    return IMUTEXT_OK;
  });
}

imutext_status imutext_stream_poll(imutext_stream* s, imutext_pose* pose, int* got) {
  IMUTEXT_NEED(s);
  IMUTEXT_NEED(pose);
  IMUTEXT_NEED(got);
  if (s->fn) return fail(IMUTEXT_ERROR, "imutext_stream_poll: the stream delivers through its callback");
  StreamPose p;
  *got = s->s->poll(p) ? 1 : 0;
  if (*got) *pose = imutext_pose{p.frame, p.head_out, p.rotmat, p.sigma};
  return IMUTEXT_OK;
}

imutext_status imutext_stream_destroy(imutext_stream* s) {
  delete s;
  return IMUTEXT_OK;
}

imutext_status imutext_read_f32(const char* path, const char* name, float* buf, size_t capacity, int64_t shape[8],
                                int* ndim) {
  IMUTEXT_NEED(path);
  IMUTEXT_NEED(name);
  IMUTEXT_NEED(shape);
  IMUTEXT_NEED(ndim);
  return guard([&] {
    const SafeTensors st = SafeTensors::open(path);
    if (!st.has(name)) throw Error(std::string(path) + ": no tensor '" + name + "'");
    const auto& info = st.info(name);
    if (info.shape.size() > 8) throw Error(std::string(path) + ": tensor '" + name + "' has more than 8 dimensions");
    size_t count = 1;
    *ndim = static_cast<int>(info.shape.size());
    for (size_t i = 0; i < info.shape.size(); ++i)
      shape[i] = info.shape[i], count *= static_cast<size_t>(info.shape[i]);
    if (!buf) return IMUTEXT_OK;
    if (capacity < count)
      return fail(IMUTEXT_ERROR_BUFFER, std::string("imutext_read_f32: '") + name + "' has " + std::to_string(count) +
                                            " elements, the buffer " + std::to_string(capacity));
    const auto v = st.to_f32(name);
    std::memcpy(buf, v.data(), v.size() * sizeof(float));
    return IMUTEXT_OK;
  });
}

}  // extern "C"
