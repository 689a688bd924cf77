#include "model/graph/plain_graph.h"

#include <cmath>
#include <string>

#include "kernels/activation/activation.h"
#include "kernels/attention/attention.h"
#include "kernels/gemm/gemm.h"
#include "kernels/layernorm/layernorm.h"
#include "kernels/pose/pose.h"
#include "model/graph/preprocess.h"

namespace imutext {
namespace {

using Buf = std::vector<float>;

// The plain engine's view of the weights: Linear and LayerNorm by state_dict prefix.
class Net {
 public:
  explicit Net(const Params& p) : p_(p) {}

  // y[M, N] (=, GELU, or +=) x[M, K]·Wᵀ + b for the Linear `prefix`.
  void linear(const std::string& prefix, const float* x, int M, float* y, Epilogue epi = Epilogue::kBias) const {
    // nn.MultiheadAttention names its packed projection in_proj_weight / in_proj_bias.
    const bool packed = prefix.size() >= 7 && prefix.compare(prefix.size() - 7, 7, "in_proj") == 0;
    const auto w = p_.get(prefix + (packed ? "_weight" : ".weight"));
    const std::string bname = prefix + (packed ? "_bias" : ".bias");
    const float* b = p_.has(bname) ? p_.ptr(bname) : nullptr;
    // The only bias-free Linear (merge.reduction) is square, [2D, 2D].
    const int N = b ? static_cast<int>(p_.get(bname).size())
                    : static_cast<int>(std::lround(std::sqrt(static_cast<double>(w.size()))));
    const int K = static_cast<int>(w.size()) / N;
    gemm_ref({.M = M, .N = N, .K = K, .x = x, .ldx = K, .w = w.data(), .bias = b, .y = y, .ldy = N, .epilogue = epi});
  }

  void layernorm(const std::string& prefix, const float* x, int rows, float* y) const {
    const auto g = p_.get(prefix + ".weight");
    const int dim = static_cast<int>(g.size());
    layernorm_ref(x, rows, dim, dim, g.data(), p_.ptr(prefix + ".bias"), Config::kLayerNormEps, y, dim);
  }

  const float* ptr(const std::string& name) const { return p_.ptr(name); }

 private:
  const Params& p_;
};

void emit(const TraceFn& trace, const std::string& name, const Buf& b, std::vector<int64_t> shape) {
  if (trace) trace(name, b.data(), std::move(shape));
}

// Pre-LN MLP sub-block: x += fc2(GELU(fc1(LN(x)))).
void mlp_residual(const Net& net, const std::string& norm, const std::string& mlp, Buf& x, int rows, int dim,
                  int hidden) {
  Buf n(static_cast<size_t>(rows) * dim), h(static_cast<size_t>(rows) * hidden);
  net.layernorm(norm, x.data(), rows, n.data());
  net.linear(mlp + ".fc1", n.data(), rows, h.data(), Epilogue::kBiasGelu);
  net.linear(mlp + ".fc2", h.data(), rows, x.data(), Epilogue::kBiasResidual);
}

// Pre-LN window-attention sub-block: x += proj(WSA(LN(x))).
void window_attention_residual(const Net& net, const std::string& prefix, const std::string& norm, Buf& x, int L, int D,
                               int heads, int window, int bias_window, int shift) {
  Buf n(static_cast<size_t>(L) * D), qkv(static_cast<size_t>(L) * 3 * D), att(static_cast<size_t>(L) * D);
  net.layernorm(norm, x.data(), L, n.data());
  net.linear(prefix + ".qkv", n.data(), L, qkv.data());
  window_attention_ref({.qkv = qkv.data(),
                        .out = att.data(),
                        .L = L,
                        .D = D,
                        .heads = heads,
                        .window = window,
                        .bias_window = bias_window,
                        .shift = shift,
                        .rel_bias = net.ptr(prefix + ".rel_bias")});
  net.linear(prefix + ".proj", att.data(), L, x.data(), Epilogue::kBiasResidual);
}

// Pre-LN plain self-attention sub-block (text blocks and CLIP blocks).
void self_attention_residual(const Net& net, const std::string& norm, const std::string& qkv_w, const std::string& proj,
                             Buf& x, int L, int w, int heads, bool causal) {
  Buf n(static_cast<size_t>(L) * w), qkv(static_cast<size_t>(L) * 3 * w), att(static_cast<size_t>(L) * w);
  net.layernorm(norm, x.data(), L, n.data());
  net.linear(qkv_w, n.data(), L, qkv.data());
  self_attention_ref(qkv.data(), L, w, heads, causal, nullptr, att.data());
  net.linear(proj, att.data(), L, x.data(), Epilogue::kBiasResidual);
}

// ---- §3 Sensor encoder --------------------------------------------------------------
struct SensorOut {
  Buf sigma;  // [T, 72]
  Buf O;      // [T, C]
};

SensorOut sensor_encoder(const Net& net, const Config& cfg, const float* x, const TraceFn& trace) {
  const int T = cfg.frames, c = cfg.sensor_dim, rows = T * 6;
  SensorOut r;
  // 1. Uncertainty: σ = softplus(fc2(GELU(fc1(x)))) + floor, and u_k = Σ σ per sensor.
  Buf h(static_cast<size_t>(T) * cfg.unc_hidden);
  const int F = cfg.imu_floats();
  r.sigma.resize(static_cast<size_t>(T) * cfg.sigma_floats());
  net.linear("sensor.unc.fc1", x, T, h.data(), Epilogue::kBiasGelu);
  net.linear("sensor.unc.fc2", h.data(), T, r.sigma.data());
  for (float& s : r.sigma) s = softplus_ref(s) + cfg.sigma_floor;
  Buf u(static_cast<size_t>(T) * 6, 0.f);
  for (int t = 0; t < T; ++t)
    for (int k = 0; k < 6; ++k) {
      double acc = 0.0;
      for (int j = 0; j < 12; ++j) acc += r.sigma[t * F + k * 12 + j];
      u[t * 6 + k] = static_cast<float>(acc);
    }
  emit(trace, "sensor.u", u, {T, 6});

  // 3. Embedding z_s = x_s · E[s] + e[s] + pos[s] (x̃ = x at inference).
  const float *E = net.ptr("sensor.embed.weight"), *e = net.ptr("sensor.embed.bias"), *pos = net.ptr("sensor.pos");
  Buf z(static_cast<size_t>(rows) * c);
  for (int t = 0; t < T; ++t)
    for (int s = 0; s < 6; ++s)
      for (int i = 0; i < c; ++i) {
        double acc = e[s * c + i];
        for (int j = 0; j < 12; ++j) acc += static_cast<double>(x[t * F + s * 12 + j]) * E[(s * 12 + j) * c + i];
        z[(t * 6 + s) * c + i] = static_cast<float>(acc + pos[s * c + i]);
      }
  emit(trace, "sensor.embed.out", z, {T, 6, c});

  // 4. UGSA blocks over the 6 tokens of each frame.
  for (int b = 0; b < cfg.sensor_depth; ++b) {
    const std::string p = "sensor.blocks." + std::to_string(b);
    Buf n(z.size()), qkv(z.size() * 3), att(z.size());
    net.layernorm(p + ".norm1", z.data(), rows, n.data());
    net.linear(p + ".attn.qkv", n.data(), rows, qkv.data());
    ugsa_attention_ref(qkv.data(), u.data(), T, c, cfg.sensor_heads, att.data());
    net.linear(p + ".attn.proj", att.data(), rows, z.data(), Epilogue::kBiasResidual);
    mlp_residual(net, p + ".norm2", p + ".mlp", z, rows, c, cfg.sensor_mlp);
    emit(trace, p + ".out", z, {T, 6, c});
  }

  // 5. O_t = flatten(LN(z)): [T·6, c] is already [T, 6c] in memory.
  r.O.resize(z.size());
  net.layernorm("sensor.norm", z.data(), rows, r.O.data());
  emit(trace, "sensor.out", r.O, {T, cfg.dim});
  return r;
}

// ---- §4 Hierarchical Temporal Transformer ---------------------------------------------
struct HttOut {
  Buf F;    // [T, C]
  Buf cls;  // [C]
};

HttOut htt(const Net& net, const Config& cfg, Buf x, const TraceFn& trace) {
  const int S = cfg.stages();
  for (int s = 0; s < S; ++s) {
    const int L = cfg.stage_tokens(s), D = cfg.stage_width(s), I = cfg.stage_window(s);
    const std::string sp = "htt.stages." + std::to_string(s);
    for (int b = 0; b < cfg.depths[s]; ++b) {
      const std::string p = sp + ".blocks." + std::to_string(b);
      const int shift = (b % 2 == 1 && cfg.stage_shifts(s)) ? I / 2 : 0;
      window_attention_residual(net, p + ".attn", p + ".norm1", x, L, D, cfg.heads[s], I, cfg.window, shift);
      mlp_residual(net, p + ".norm2", p + ".mlp", x, L, D, cfg.mlp_ratio * D);
      emit(trace, p + ".out", x, {L, D});
    }
    emit(trace, sp + ".out", x, {L, D});
    if (s + 1 < S) {
      // Patch merge: [L, D] viewed as [L/2, 2D] is exactly y_i = [x_2i, x_2i+1].
      Buf n(x.size()), y(x.size());
      net.layernorm(sp + ".merge.norm", x.data(), L / 2, n.data());
      net.linear(sp + ".merge.reduction", n.data(), L / 2, y.data());
      x = std::move(y);
      emit(trace, sp + ".merge.out", x, {L / 2, 2 * D});
    }
  }
  // Restore: [T/2^(S−1), D_last] viewed as [T, C] is the reshape of SPEC §4.
  const int Ll = cfg.stage_tokens(S - 1);
  HttOut r;
  Buf n(x.size());
  r.F.resize(x.size());
  net.layernorm("htt.norm", x.data(), Ll, n.data());
  net.linear("htt.restore", n.data(), Ll, r.F.data());
  emit(trace, "htt.out", r.F, {cfg.frames, cfg.dim});

  // Sensor CLS: cls(mean_t F).
  const int T = cfg.frames, C = cfg.dim;
  Buf mean(C);
  for (int i = 0; i < C; ++i) {
    double acc = 0.0;
    for (int t = 0; t < T; ++t) acc += r.F[t * C + i];
    mean[i] = static_cast<float>(acc / T);
  }
  r.cls.resize(C);
  net.linear("htt.cls", mean.data(), 1, r.cls.data());
  emit(trace, "htt.cls.out", r.cls, {C});
  return r;
}

// ---- §5 Text encoder -------------------------------------------------------------------
Buf text_encoder(const Net& net, const Model& model, const WindowLabels& lb, const TraceFn& trace) {
  const Config& cfg = model.config;
  const TextConfig& tc = *cfg.text;
  const int w = tc.width, N = lb.n, C = cfg.dim;
  // 1. Frozen CLIP features, from the bank or the tower.
  Buf clip = lb.clip;
  if (clip.empty()) {
    clip.resize(static_cast<size_t>(N) * w);
    for (int i = 0; i < N; ++i) {
      const Buf f = clip_feature_plain(model, lb.tokens.data() + static_cast<size_t>(i) * tc.context);
      std::copy(f.begin(), f.end(), clip.begin() + static_cast<size_t>(i) * w);
    }
  }
  emit(trace, "text.clip.out", clip, {N, w});

  // 2–3. w̄_i = clip_i + sinusoid_w(time_i) + group[g_i], CLS prepended.
  Buf x(static_cast<size_t>(N + 1) * w);
  const float *cls = net.ptr("text.cls"), *group = net.ptr("text.group");
  std::copy(cls, cls + w, x.begin());
  for (int i = 0; i < N; ++i) {
    float* r = x.data() + static_cast<size_t>(i + 1) * w;
    for (int d = 0; d < w; ++d) r[d] = clip[static_cast<size_t>(i) * w + d];
    sinusoid(lb.time[i], w, r, /*accumulate=*/true);
    for (int d = 0; d < w; ++d) r[d] += group[lb.group[i] * w + d];
  }
  emit(trace, "text.in", x, {N + 1, w});
  for (int b = 0; b < tc.layers; ++b) {
    const std::string p = "text.blocks." + std::to_string(b);
    self_attention_residual(net, p + ".norm1", p + ".attn.qkv", p + ".attn.proj", x, N + 1, w, tc.heads,
                            /*causal=*/false);
    mlp_residual(net, p + ".norm2", p + ".mlp", x, N + 1, w, tc.mlp);
    emit(trace, p + ".out", x, {N + 1, w});
  }
  Buf n(x.size()), M(static_cast<size_t>(N + 1) * C);
  net.layernorm("text.norm", x.data(), N + 1, n.data());
  net.linear("text.proj", n.data(), N + 1, M.data());
  emit(trace, "text.out", M, {N + 1, C});
  return M;
}

// ---- §6 Text–sensor fusion ---------------------------------------------------------------
Buf fusion(const Net& net, const Config& cfg, const Buf& F, const Buf& M, const WindowLabels& lb,
           const TraceFn& trace) {
  const int T = cfg.frames, C = cfg.dim, N = lb.n, H = cfg.fusion->heads;
  const float* fg = net.ptr("fusion.group");
  Buf x = F;
  for (int t = 0; t < T; ++t) {
    float* r = x.data() + static_cast<size_t>(t) * C;
    sinusoid(t, C, r, /*accumulate=*/true);
    for (int d = 0; d < C; ++d) r[d] += fg[d];
  }
  emit(trace, "fusion.in", x, {T, C});
  Buf m = M;
  for (int i = 0; i <= N; ++i) {
    float* r = m.data() + static_cast<size_t>(i) * C;
    for (int d = 0; d < C; ++d) r[d] += fg[C + d];
    if (i >= 1) sinusoid(lb.time[i - 1], C, r, /*accumulate=*/true);
  }
  emit(trace, "fusion.text_in", m, {N + 1, C});

  const int I = cfg.stage_window(0);
  for (int b = 0; b < cfg.fusion->depth; ++b) {
    const std::string p = "fusion.blocks." + std::to_string(b);
    window_attention_residual(net, p + ".wattn", p + ".norm1", x, T, C, H, I, cfg.window, 0);
    // Cross-attention: queries from LN2(x), keys/values from LNt(m); K/V once per block.
    Buf n(x.size()), q(x.size()), att(x.size()), mt(m.size()), kv(m.size() * 2);
    net.layernorm(p + ".norm2", x.data(), T, n.data());
    net.linear(p + ".xattn.q", n.data(), T, q.data());
    net.layernorm(p + ".norm_text", m.data(), N + 1, mt.data());
    net.linear(p + ".xattn.kv", mt.data(), N + 1, kv.data());
    cross_attention_ref(q.data(), kv.data(), T, N + 1, C, H, nullptr, att.data());
    net.linear(p + ".xattn.proj", att.data(), T, x.data(), Epilogue::kBiasResidual);
    mlp_residual(net, p + ".norm3", p + ".mlp", x, T, C, cfg.mlp_ratio * C);
    emit(trace, p + ".out", x, {T, C});
  }
  emit(trace, "fusion.out", x, {T, C});
  return x;
}

float cosine_similarity(const Buf& a, const float* b, int n) {
  double ab = 0.0, aa = 0.0, bb = 0.0;
  for (int i = 0; i < n; ++i) {
    ab += static_cast<double>(a[i]) * b[i];
    aa += static_cast<double>(a[i]) * a[i];
    bb += static_cast<double>(b[i]) * b[i];
  }
  // As F.cosine_similarity: x·y / sqrt(max(‖x‖²‖y‖², eps²)), eps = 1e-8.
  return static_cast<float>(ab / std::sqrt(std::max(aa * bb, 1e-16)));
}

}  // namespace

std::vector<float> clip_feature_plain(const Model& model, const int32_t* tokens) {
  const TextConfig& tc = *model.config.text;
  const Net net(model.params);
  if (!model.params.has_clip()) throw Error(model.path + ": the model has no text.clip.* tensors; use a label bank");
  int eot = -1;
  for (int i = 0; i < tc.context; ++i) {
    if (tokens[i] < 0 || tokens[i] >= tc.vocab)
      throw Error("label_tokens: token id " + std::to_string(tokens[i]) + " at position " + std::to_string(i) +
                  " is outside the vocabulary [0, " + std::to_string(tc.vocab) + ")");
    if (eot < 0 && tokens[i] == tc.eot) eot = i;
  }
  if (eot < 0) throw Error("label_tokens: a label has no EOT token (" + std::to_string(tc.eot) + ")");
  const int L = eot + 1, w = tc.width;
  Buf x(static_cast<size_t>(L) * w);
  const float *emb = net.ptr("text.clip.token_embedding.weight"), *pos = net.ptr("text.clip.positional_embedding");
  for (int i = 0; i < L; ++i)
    for (int d = 0; d < w; ++d)
      x[static_cast<size_t>(i) * w + d] = emb[static_cast<size_t>(tokens[i]) * w + d] + pos[i * w + d];
  for (int b = 0; b < tc.clip_layers; ++b) {
    const std::string p = "text.clip.transformer.resblocks." + std::to_string(b);
    self_attention_residual(net, p + ".ln_1", p + ".attn.in_proj", p + ".attn.out_proj", x, L, w, tc.heads,
                            /*causal=*/true);
    // CLIP MLP with QuickGELU: x += c_proj(QuickGELU(c_fc(ln_2(x)))).
    Buf n(x.size()), h(x.size() * 4);
    net.layernorm(p + ".ln_2", x.data(), L, n.data());
    net.linear(p + ".mlp.c_fc", n.data(), L, h.data());
    quick_gelu_ref(h.data(), static_cast<int>(h.size()));
    net.linear(p + ".mlp.c_proj", h.data(), L, x.data(), Epilogue::kBiasResidual);
  }
  return Buf(x.begin() + static_cast<size_t>(eot) * w, x.begin() + static_cast<size_t>(L) * w);
}

WindowOutputs run_window_plain(const Model& model, const float* imu, const WindowLabels* labels, const TraceFn& trace) {
  const Config& cfg = model.config;
  check_window_inputs(cfg, imu, labels, model.path);
  const Net net(model.params);
  const int T = cfg.frames, C = cfg.dim, Y = cfg.head_out();

  SensorOut sensor = sensor_encoder(net, cfg, imu, trace);
  HttOut h = htt(net, cfg, std::move(sensor.O), trace);
  WindowOutputs out;
  Buf x = std::move(h.F);
  if (labels) {
    const Buf M = text_encoder(net, model, *labels, trace);
    x = fusion(net, cfg, x, M, *labels, trace);
    out.has_sim = true;
    out.sim = cosine_similarity(h.cls, M.data(), C);
  }

  // §7 Head: y = fc2(GELU(fc1(x))), then 6D → rotation matrices.
  Buf hid(static_cast<size_t>(T) * C);
  out.head_out.resize(static_cast<size_t>(T) * Y);
  net.linear("head.fc1", x.data(), T, hid.data(), Epilogue::kBiasGelu);
  net.linear("head.fc2", hid.data(), T, out.head_out.data());
  emit(trace, "head.out", out.head_out, {T, Y});
  const int J = cfg.num_joints();
  out.rotmat.resize(static_cast<size_t>(T) * cfg.rotmat_floats());
  for (int t = 0; t < T; ++t)
    for (int j = 0; j < J; ++j)
      rot6d_to_rotmat_ref(out.head_out.data() + static_cast<size_t>(t) * Y + j * 6,
                          out.rotmat.data() + (static_cast<size_t>(t) * J + j) * 9);
  out.sigma = std::move(sensor.sigma);
  check_window_outputs(cfg, out, model.path);
  return out;
}

}  // namespace imutext
