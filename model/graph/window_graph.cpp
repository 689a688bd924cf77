// The window graph of SPEC §3–§7 as a plan: one builder call per op, in SPEC order.
// Everything the run needs — packed panels, window-attention tables, folded constant
// tables, buffer roles, barriers — comes out of this one description.
#include "model/graph/window_graph.h"

#include <algorithm>
#include <string>
#include <vector>

#include "model/graph/ops/ops.h"
#include "model/graph/preprocess.h"

namespace imutext {

using plan::Builder;
using plan::Dim;
using plan::OpCode;
using plan::Var;
using namespace plan::ops;  // the operand names

void build_window_graph(Builder& g, const Config& cfg, WindowBuffers& b) {
  const int T = cfg.frames, C = cfg.dim, c = cfg.sensor_dim, F = cfg.imu_floats(), S = Config::kSensors;
  const size_t R = static_cast<size_t>(T) * C;
  // units: the last HTT stage's tokens (each 2^(stages−1) frames; Config checks T divides)
  g.frames(T, T >> (cfg.stages() - 1));
  // Buffers by role, each reused by every op of that role: the residual stream x, its
  // normed copy n, qkv, attention output, MLP hidden; the text side likewise.
  const size_t hid = std::max({static_cast<size_t>(cfg.mlp_ratio) * R, static_cast<size_t>(T) * S * cfg.sensor_mlp, R});
  b.imu = g.external("imu");
  b.head = g.external("head_out");
  b.sigma_out = g.external("sigma");
  b.rotmat = g.external("rotmat");
  int x = g.buffer("x", R), n = g.buffer("n", R);
  const int qkv = g.buffer("qkv", 3 * R), att = g.buffer("att", R), h = g.buffer("hid", hid);
  const int sigma = g.buffer("sigma", static_cast<size_t>(T) * F), u = g.buffer("u", static_cast<size_t>(T) * S);
  // Its own buffer: laid out [T, unc_hidden], not as the sensor MLP's [T·6, sensor_mlp],
  // so the by-frames sensor encoder needs no barrier between them.
  const int uh = g.buffer("unc.hid", static_cast<size_t>(T) * cfg.unc_hidden);
  // §3 is per frame: its rows count frames (T in a window, a stream's new frames).
  const Dim frames(Var::kFrames), tokens(Var::kFrames, 0, S);

  // Where the tail starts (Builder::tail): after the last op that mixes frames.
  size_t tail = 0;
  // x += proj(attention(qkv(LN1(x)))), `attend` adding the attention op itself.
  auto attention_block = [&](const std::string& pre, const char* attn, int xs, int ns, int q, int a, Dim rows, int D,
                             auto attend) {
    g.layernorm(pre + ".norm1", xs, ns, rows, D);
    g.linear(pre + "." + attn + ".qkv", ns, q, rows, D, 3 * D, Epilogue::kBias);
    attend();
    tail = g.ops();
    if (g.last().label.empty()) g.last().label = pre + "." + attn;
    g.linear(pre + "." + attn + ".proj", a, xs, rows, D, D, Epilogue::kBiasResidual);
  };
  // x += fc2(GELU(fc1(norm(x)))).
  auto mlp_block = [&](const std::string& pre, const std::string& norm, int xs, int ns, int hs, Dim rows, int D,
                       int hidden) {
    g.layernorm(pre + "." + norm, xs, ns, rows, D);
    g.linear(pre + ".mlp.fc1", ns, hs, rows, D, hidden, Epilogue::kBiasGelu);
    g.linear(pre + ".mlp.fc2", hs, xs, rows, hidden, D, Epilogue::kBiasResidual);
  };

  // §3.1 Uncertainty σ = softplus(fc2(GELU(fc1(x)))) + floor; u_k = Σ σ per sensor;
  // §3.3 embedding z_s = x_s·E[s] + (e[s] + pos[s]), into x as [T·6, c].
  g.linear("sensor.unc.fc1", b.imu, uh, frames, F, cfg.unc_hidden, Epilogue::kBiasGelu);
  g.linear("sensor.unc.fc2", uh, sigma, frames, cfg.unc_hidden, F, Epilogue::kBias);
  {
    // The embedding runs as one float32 GEMM per sensor (x_s [frames, 12] → [frames, c],
    // bias e[s] + pos[s]) in both precisions: SPEC §10 rounds only the Linears.
    const int J = Config::kSensorChannels;
    const size_t per = gemm_packed_floats(c, J, g.isa(), GemmType::kF32);
    float* packed = g.take(S * per);
    if (packed && g.param("sensor.pos")) {
      const float *E = g.param("sensor.embed.weight"), *e = g.param("sensor.embed.bias"), *pos = g.param("sensor.pos");
      std::vector<float> w(static_cast<size_t>(c) * J), bias(c);
      for (int k = 0; k < S; ++k) {
        for (int i = 0; i < c; ++i) {
          bias[i] = e[k * c + i] + pos[k * c + i];
          for (int j = 0; j < J; ++j) w[i * J + j] = E[(k * J + j) * c + i];  // E[s] is [12, c]: W = E[s]ᵀ
        }
        gemm_pack(w.data(), bias.data(), c, J, g.isa(), packed + k * per, GemmType::kF32);
      }
    }
    // σ in place and its sums, then the six embedding GEMMs, each on its sensor's 12
    // columns of the frame and into its rows of the [T·6, c] tokens: by frames, so no
    // barrier between them.
    plan::Op& o = g.op(OpCode::kSensorSigma, {sigma}, {sigma, u});
    o.label = "sensor.unc";
    o.io[SigmaIo::sigma] = sigma, o.io[SigmaIo::u] = u, o.M = frames, o.f = cfg.sigma_floor;
    o.activation = &g.activation();
    g.trace("sensor.u", u, {frames, S});
    const GemmFn f32 = gemm_variant(g.isa(), GemmType::kF32).run;
    for (int k = 0; k < S; ++k) {
      PackedGemm wk = gemm_packed(packed ? packed + k * per : nullptr, c, J, g.isa(), GemmType::kF32);
      g.linear_packed("sensor.embed." + std::to_string(k), wk, f32, b.imu, static_cast<size_t>(k) * J, F, x,
                      static_cast<size_t>(k) * c, S * c, frames, Epilogue::kBias);
    }
    g.trace("sensor.embed.out", x, {frames, S, c});
  }
  // §3.4 UGSA blocks over the T·6 sensor tokens.
  for (int i = 0; i < cfg.sensor_depth; ++i) {
    const std::string pre = "sensor.blocks." + std::to_string(i);
    attention_block(pre, "attn", x, n, qkv, att, tokens, c, [&] { g.ugsa(qkv, u, att, frames, c, cfg.sensor_heads); });
    mlp_block(pre, "norm2", x, n, h, tokens, c, cfg.sensor_mlp);
    g.trace(pre + ".out", x, {frames, S, c});
  }
  // §3.5 O = flatten(LN(z)): [T·6, c] is [T, C]; the normed copy becomes the stream.
  g.layernorm("sensor.norm", x, n, tokens, c);
  std::swap(x, n);
  g.trace("sensor.out", x, {frames, C});
  b.sensor_out = x, b.sigma = sigma, b.sensor_ops = g.ops();

  // §4 HTT stages of Swin blocks, window attention alternately shifted.
  for (int s = 0; s < cfg.stages(); ++s) {
    const int L = cfg.stage_tokens(s), D = cfg.stage_width(s), I = cfg.stage_window(s);
    const std::string st = "htt.stages." + std::to_string(s);
    for (int i = 0; i < cfg.depths[s]; ++i) {
      const std::string pre = st + ".blocks." + std::to_string(i);
      const int shift = (i % 2 == 1 && cfg.stage_shifts(s)) ? I / 2 : 0;
      attention_block(pre, "attn", x, n, qkv, att, L, D, [&] {
        g.window_attention(pre + ".attn.rel_bias", qkv, att, L, D, cfg.heads[s], I, cfg.window, shift);
      });
      mlp_block(pre, "norm2", x, n, h, L, D, cfg.mlp_ratio * D);
      g.trace(pre + ".out", x, {L, D});
    }
    g.trace(st + ".out", x, {L, D});
    if (s + 1 < cfg.stages()) {
      // Patch merge: x [L, D] read as [L/2, 2D] (the pairs are adjacent rows).
      g.layernorm(st + ".merge.norm", x, n, L / 2, 2 * D);
      g.linear(st + ".merge.reduction", n, x, L / 2, 2 * D, 2 * D, Epilogue::kBias, /*bias=*/false);
      g.trace(st + ".merge.out", x, {L / 2, 2 * D});
    }
  }
  // Restore: [T/2^(S−1), D_last] is [T, C] in memory.
  const int Ll = cfg.stage_tokens(cfg.stages() - 1), Dl = cfg.stage_width(cfg.stages() - 1);
  g.layernorm("htt.norm", x, n, Ll, Dl);
  g.linear("htt.restore", n, x, Ll, Dl, Dl, Epilogue::kBias);
  g.trace("htt.out", x, {T, C});

  // Sensor CLS, cls(mean_t F): for the agreement score (offline models), or traced.
  const int mean = g.buffer("mean", C), cls = g.buffer("cls", C);
  {
    plan::Op& o = g.op(OpCode::kMeanRows, {x}, {mean});
    o.label = "htt.mean";
    o.io[MeanIo::x] = x, o.io[MeanIo::mean] = mean, o.M = T, o.K = C;
    o.trace_only = !cfg.offline();
    g.linear("htt.cls", mean, cls, 1, C, C, Epilogue::kBias);
    g.last().trace_only = !cfg.offline();
    g.trace("htt.cls.out", cls, {C});
  }

  if (cfg.offline()) {
    const TextConfig& tc = *cfg.text;
    const int w = tc.width;
    const size_t nmax = static_cast<size_t>(cfg.max_labels) + 1;
    const Dim rows(Var::kTextRows);  // the labels and the CLS token
    b.clip = g.external("clip");
    b.label_time = g.external("label.time"), b.label_group = g.external("label.group"), b.sim = g.external("sim");
    const int tx = g.buffer("text.x", nmax * w), tn = g.buffer("text.n", nmax * w);
    const int tqkv = g.buffer("text.qkv", nmax * 3 * w), tatt = g.buffer("text.att", nmax * w);
    const int thid = g.buffer("text.hid", nmax * tc.mlp);
    const int m = g.buffer("m", nmax * C), mt = g.buffer("m.n", nmax * C), kv = g.buffer("kv", nmax * 2 * C);
    b.text_out = g.buffer("text.out", nmax * C);  // M as §5 leaves it, kept for reuse
    b.text_begin = g.ops();
    // §5 text: w̄_i = clip_i + sinusoid_w(time_i) + group[g_i], CLS first.
    {
      plan::Op& o = g.op(OpCode::kTextInput, {b.clip, b.label_time, b.label_group}, {tx});
      o.label = "text.in";
      o.io[TextInputIo::clip] = b.clip, o.io[TextInputIo::time] = b.label_time;
      o.io[TextInputIo::group] = b.label_group, o.io[TextInputIo::out] = tx, o.M = rows, o.K = w;
      o.c[TextInputC::cls] = g.constant("text.cls"), o.c[TextInputC::group] = g.constant("text.group");
      o.divisors = sinusoid_divisors(w);
      g.trace("text.clip.out", b.clip, {Dim(Var::kLabels), w});
      g.trace("text.in", tx, {rows, w});
    }
    for (int i = 0; i < tc.layers; ++i) {
      const std::string pre = "text.blocks." + std::to_string(i);
      attention_block(pre, "attn", tx, tn, tqkv, tatt, rows, w,
                      [&] { g.self_attention(tqkv, tatt, rows, w, tc.heads); });
      mlp_block(pre, "norm2", tx, tn, thid, rows, w, tc.mlp);
      g.trace(pre + ".out", tx, {rows, w});
    }
    g.layernorm("text.norm", tx, tn, rows, w);
    g.linear("text.proj", tn, b.text_out, rows, w, C, Epilogue::kBias);
    g.trace("text.out", b.text_out, {rows, C});
    b.text_end = g.ops();

    // §6 fusion inputs: sim = cos(F_cls, M_0) before M gets its group and sinusoid;
    // F += sinusoid_C(t) + group[0], folded into one table at load.
    {
      plan::Op& o = g.op(OpCode::kFusionText, {cls, b.text_out, b.label_time}, {m, b.sim});
      o.label = "fusion.text_in";
      o.io[FusionTextIo::cls] = cls, o.io[FusionTextIo::text] = b.text_out, o.io[FusionTextIo::time] = b.label_time;
      o.io[FusionTextIo::out] = m, o.io[FusionTextIo::sim] = b.sim;
      o.M = rows, o.K = C;
      o.divisors = sinusoid_divisors(C);
      const float* group = g.constant("fusion.group");
      o.c[FusionTextC::group] = group ? group + C : nullptr;
    }
    {
      float* add = g.take(R);
      if (add && g.param("fusion.group"))
        for (int t = 0; t < T; ++t) {
          sinusoid(t, C, add + static_cast<size_t>(t) * C, false);
          for (int d = 0; d < C; ++d) add[t * C + d] += g.param("fusion.group")[d];
        }
      plan::Op& o = g.op(OpCode::kAddTable, {x}, {x});
      o.label = "fusion.in";
      o.io[AddTableIo::x] = x, o.M = T, o.K = C, o.c[AddTableC::table] = add;
      g.trace("fusion.in", x, {T, C});
      g.trace("fusion.text_in", m, {rows, C});
    }
    const int heads = cfg.fusion->heads, I = cfg.stage_window(0);
    for (int i = 0; i < cfg.fusion->depth; ++i) {
      const std::string pre = "fusion.blocks." + std::to_string(i);
      // Window self-attention over frames, with the text rows normed alongside.
      g.layernorm(pre + ".norm1", x, n, T, C);
      g.layernorm(pre + ".norm_text", m, mt, rows, C);
      g.linear(pre + ".wattn.qkv", n, qkv, T, C, 3 * C, Epilogue::kBias);
      g.linear(pre + ".xattn.kv", mt, kv, rows, C, 2 * C, Epilogue::kBias);
      g.window_attention(pre + ".wattn.rel_bias", qkv, att, T, C, heads, I, cfg.window, 0);
      g.linear(pre + ".wattn.proj", att, x, T, C, C, Epilogue::kBiasResidual);
      // Cross-attention from frames to the text rows.
      g.layernorm(pre + ".norm2", x, n, T, C);
      g.linear(pre + ".xattn.q", n, qkv, T, C, C, Epilogue::kBias);
      g.cross_attention(qkv, kv, att, T, rows, C, heads);
      g.last().label = pre + ".xattn";
      tail = g.ops();
      g.linear(pre + ".xattn.proj", att, x, T, C, C, Epilogue::kBiasResidual);
      mlp_block(pre, "norm3", x, n, h, T, C, cfg.mlp_ratio * C);
      g.trace(pre + ".out", x, {T, C});
    }
    g.trace("fusion.out", x, {T, C});
  }

  // §7 head, σ out and 6D → rotation matrices.
  const int Y = cfg.head_out();
  g.linear("head.fc1", x, n, T, C, C, Epilogue::kBiasGelu);
  g.linear("head.fc2", n, b.head, T, C, Y, Epilogue::kBias);
  g.trace("head.out", b.head, {T, Y});
  plan::Op& o = g.op(OpCode::kPoseOutput, {b.head, sigma}, {b.rotmat, b.sigma_out});
  o.label = "head.rotmat";
  o.io[PoseIo::head] = b.head, o.io[PoseIo::sigma] = sigma, o.io[PoseIo::rotmat] = b.rotmat;
  o.io[PoseIo::sigma_out] = b.sigma_out, o.M = T, o.K = Y, o.N = cfg.num_joints();
  o.pose = &g.pose();
  // The rest is per token or per frame: a stream hop computes only its emitted frames' units.
  g.tail(tail);
}

}  // namespace imutext
