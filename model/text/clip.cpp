#include "model/text/clip.h"

#include <omp.h>

#include <string>

#include "kernels/activation/activation.h"
#include "kernels/attention/attention.h"
#include "model/graph/team.h"

namespace imutext {

ClipTower::ClipTower(const Model& model, int threads, Isa isa) : model_(model), threads_(threads) {
  const Config& cfg = model.config;
  if (!cfg.offline() || !model.params.has_clip())
    throw Error(model.path + ": no text.clip.* tensors, so no CLIP tower (use a label bank)");
  if (threads < 1) throw Error("clip tower: threads must be >= 1, got " + std::to_string(threads));
  check_fast_engine_limits(cfg, model.path);
  const TextConfig& tc = *cfg.text;
  const int w = tc.width;
  const Params& p = model.params;
  // Packed weights: four Linears per layer, laid out back to back.
  const int shapes[4][2] = {{3 * w, w}, {w, w}, {4 * w, w}, {w, 4 * w}};
  size_t total = 0;
  for (int l = 0; l < tc.clip_layers; ++l)
    for (const auto& s : shapes) total += team::round_up(gemm_packed_floats(s[0], s[1], isa));
  packed_ = AlignedFloats(total);
  float* dst = packed_.data();
  for (int l = 0; l < tc.clip_layers; ++l) {
    const std::string pre = "text.clip.transformer.resblocks." + std::to_string(l);
    const std::string wn[4] = {pre + ".attn.in_proj_weight", pre + ".attn.out_proj.weight",
                               pre + ".mlp.c_fc.weight", pre + ".mlp.c_proj.weight"};
    const std::string bn[4] = {pre + ".attn.in_proj_bias", pre + ".attn.out_proj.bias",
                               pre + ".mlp.c_fc.bias", pre + ".mlp.c_proj.bias"};
    PackedGemm g[4];
    for (int k = 0; k < 4; ++k) {
      gemm_pack(p.ptr(wn[k]), p.ptr(bn[k]), shapes[k][0], shapes[k][1], isa, dst);
      g[k] = gemm_packed(dst, shapes[k][0], shapes[k][1], isa);
      dst += team::round_up(gemm_packed_floats(shapes[k][0], shapes[k][1], isa));
    }
    layers_.push_back({p.ptr(pre + ".ln_1.weight"), p.ptr(pre + ".ln_1.bias"), p.ptr(pre + ".ln_2.weight"),
                       p.ptr(pre + ".ln_2.bias"), g[0], g[1], g[2], g[3]});
  }
  // Arena for the worst case: every label uses the whole context.
  const size_t R = static_cast<size_t>(cfg.max_labels) * tc.context;
  const size_t sizes[] = {R * w, R * w, R * 3 * w, R * w, R * 4 * w};
  float** ptrs[] = {&x_, &n_, &qkv_, &att_, &hid_};
  size_t sum = 0;
  for (size_t s : sizes) sum += team::round_up(s);
  arena_ = AlignedFloats(sum);
  size_t off = 0;
  for (size_t i = 0; i < std::size(sizes); ++i) *ptrs[i] = arena_.data() + off, off += team::round_up(sizes[i]);
  len_.resize(cfg.max_labels);
  off_.resize(cfg.max_labels);
}

void ClipTower::run(const int32_t* tokens, int n, float* features) {
  const Config& cfg = model_.config;
  const TextConfig& tc = *cfg.text;
  if (n < 0 || n > cfg.max_labels)
    throw Error("clip tower: " + std::to_string(n) + " labels, expected 0.." + std::to_string(cfg.max_labels));
  rows_ = 0;
  for (int i = 0; i < n; ++i) {
    const int32_t* t = tokens + static_cast<size_t>(i) * tc.context;
    int eot = -1;
    for (int j = 0; j < tc.context; ++j) {
      if (t[j] < 0 || t[j] >= tc.vocab)
        throw Error("label_tokens: label " + std::to_string(i) + " has token id " + std::to_string(t[j]) +
                    " at position " + std::to_string(j) + ", outside the vocabulary [0, " +
                    std::to_string(tc.vocab) + ")");
      if (eot < 0 && t[j] == tc.eot) eot = j;
    }
    if (eot < 0) throw Error("label_tokens: label " + std::to_string(i) + " has no EOT token (" + std::to_string(tc.eot) + ")");
    len_[i] = eot + 1;
    off_[i] = rows_;
    rows_ += eot + 1;
  }
  last_rows_ = rows_;
  last_full_rows_ = static_cast<int64_t>(n) * tc.context;
  if (n == 0) return;
  tokens_ = tokens;
  if (threads_ == 1) {
    forward(0, 1, n, features);
  } else {
#pragma omp parallel num_threads(threads_)
    forward(omp_get_thread_num(), omp_get_num_threads(), n, features);
  }
}

void ClipTower::forward(int tid, int nt, int n, float* features) {
  const TextConfig& tc = *model_.config.text;
  const int w = tc.width, R = rows_;
  const float* emb = model_.params.ptr("text.clip.token_embedding.weight");
  const float* pos = model_.params.ptr("text.clip.positional_embedding");
  // Embedding of the live positions: token_embedding[id] + positional_embedding[j].
  for (int i = tid; i < n; i += nt)
    for (int j = 0; j < len_[i]; ++j) {
      const float* e = emb + static_cast<size_t>(tokens_[static_cast<size_t>(i) * tc.context + j]) * w;
      float* r = x_ + static_cast<size_t>(off_[i] + j) * w;
      for (int d = 0; d < w; ++d) r[d] = e[d] + pos[j * w + d];
    }
#pragma omp barrier
  for (const Layer& l : layers_) {
    // x += out_proj(causal MHA(ln_1(x))), heads split per label.
    team::layernorm(l.ln1_g, l.ln1_b, w, x_, R, n_, tid, nt);
#pragma omp barrier
    team::linear(l.in_proj, n_, R, w, qkv_, 3 * w, Epilogue::kBias, tid, nt);
#pragma omp barrier
    for (int i = tid; i < n; i += nt)
      self_attention(qkv_ + static_cast<size_t>(off_[i]) * 3 * w, len_[i], w, tc.heads, /*causal=*/true,
                     nullptr, att_ + static_cast<size_t>(off_[i]) * w, 0, len_[i]);
#pragma omp barrier
    team::linear(l.out_proj, att_, R, w, x_, w, Epilogue::kBiasResidual, tid, nt);
#pragma omp barrier
    // x += c_proj(QuickGELU(c_fc(ln_2(x)))).
    team::layernorm(l.ln2_g, l.ln2_b, w, x_, R, n_, tid, nt);
#pragma omp barrier
    team::linear(l.c_fc, n_, R, w, hid_, 4 * w, Epilogue::kBias, tid, nt);
#pragma omp barrier
    const team::Range r = team::share(R, tid, nt);
    if (!r.empty()) quick_gelu(hid_ + static_cast<size_t>(r.b) * 4 * w, (r.e - r.b) * 4 * w);
#pragma omp barrier
    team::linear(l.c_proj, hid_, R, 4 * w, x_, w, Epilogue::kBiasResidual, tid, nt);
#pragma omp barrier
  }
  for (int i = tid; i < n; i += nt)
    std::copy_n(x_ + static_cast<size_t>(off_[i] + len_[i] - 1) * w, w, features + static_cast<size_t>(i) * w);
}

}  // namespace imutext
