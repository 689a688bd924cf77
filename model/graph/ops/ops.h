#pragma once
// The op kinds' operand names (indices into Op::io and Op::c) and the functions the op
// table (model/graph/op_table.cpp) names. One file per group, beside the kernels it
// calls: linear.cpp (kernels/gemm), norm.cpp (layernorm), attention.cpp, pose.cpp,
// elementwise.cpp (activation, tables, sums), text.cpp (§5, §6 text inputs, CLIP).
#include <cstddef>

#include "model/graph/op.h"

namespace imutext::plan::ops {

// Operands (Op::io) and constants (Op::c) by name, per kind.
struct LinearIo {  // y = x·Wᵀ + b (epilogue), x [M, ldx] at x_off, y [M, ldy] at y_off
  enum : int { x, y };
};
struct LayerNormIo {  // y = LN(x) [M, K]; c: γ, β
  enum : int { x, y };
};
struct LayerNormC {
  enum : int { gamma, beta };
};
struct UgsaIo {  // qkv [T·6, 3K], u [T, 6] → out [T·6, K]
  enum : int { qkv, u, out };
};
struct AttentionIo {  // window / self: qkv → out; cross: q, kv → out
  enum : int { qkv, kv, out };
};
struct WindowC {  // the bias + shift mask table
  enum : int { table };
};
struct SigmaIo {  // σ [T, 72] in place (pre-activation in, σ out), u [T, 6]; f: σ floor
  enum : int { sigma, u };
};
struct MeanIo {  // x [M, K] → mean [K]
  enum : int { x, mean };
};
struct TextInputIo {  // clip [n, K], times [n], groups int32 [n] → text rows [n+1, K] (CLS first); c: text.cls,
                      // text.group [2, K]
  enum : int { clip, time, group, out };
};
struct TextInputC {
  enum : int { cls, group };
};
struct FusionTextIo {  // F_cls [K], the text encoder's M [n+1, K], times [n] → M for the fusion blocks, sim [1]; c:
                       // fusion.group[1]
  enum : int { cls, text, time, out, sim };
};
struct FusionTextC {
  enum : int { group };
};
struct AddTableIo {  // x [M, K] += table
  enum : int { x };
};
struct AddTableC {
  enum : int { table };
};
struct PoseIo {  // head out [T, K], σ [T, 72] → rotmat [T, N·9], σ out [T, 72]
  enum : int { head, sigma, rotmat, sigma_out };
};
struct ClipEmbedIo {  // tokens int32 [labels, N = context], lengths, offsets int32 [labels] → x [rows, K]; c:
                      // token_embedding, positional_embedding
  enum : int { tokens, lengths, offsets, x };
};
struct ClipEmbedC {
  enum : int { token, position };
};
struct ClipAttentionIo {  // qkv [rows, 3K], lengths, offsets int32 [labels] → out [rows, K], causal per label
  enum : int { qkv, lengths, offsets, out };
};
struct QuickGeluIo {  // x [M, N] in place
  enum : int { x };
};
struct ClipGatherIo {  // x [rows, K], lengths, offsets int32 [labels] → features [labels, K] (each label's EOT row)
  enum : int { x, lengths, offsets, features };
};

// linear.cpp
void linear_run(const Op& o, const OpArgs& a);
double linear_flops(const Op& o, const Vars& v);
double linear_bytes(const Op& o, const Vars& v);
size_t linear_unit_floats(const Op& o, int buf, size_t rows, size_t g);
// norm.cpp
void layernorm_run(const Op& o, const OpArgs& a);
double layernorm_bytes(const Op& o, const Vars& v);
size_t rows_by_k_unit_floats(const Op& o, int buf, size_t rows, size_t g);  // [rows, K] buffers
// attention.cpp
void ugsa_run(const Op& o, const OpArgs& a);
double ugsa_flops(const Op& o, const Vars& v);
double qkv_bytes(const Op& o, const Vars& v);  // 3·M·K floats (UGSA, self)
size_t ugsa_unit_floats(const Op& o, int buf, size_t rows, size_t g);
void window_attention_run(const Op& o, const OpArgs& a);
double window_attention_flops(const Op& o, const Vars& v);
double window_attention_bytes(const Op& o, const Vars& v);
void self_attention_run(const Op& o, const OpArgs& a);
double keys_attention_flops(const Op& o, const Vars& v);  // M queries × keys (self, cross)
void cross_attention_run(const Op& o, const OpArgs& a);
double cross_attention_bytes(const Op& o, const Vars& v);
void clip_attention_run(const Op& o, const OpArgs& a);
// elementwise.cpp
void sigma_run(const Op& o, const OpArgs& a);
size_t sigma_unit_floats(const Op& o, int buf, size_t rows, size_t g);
void mean_rows_run(const Op& o, const OpArgs& a);
void add_table_run(const Op& o, const OpArgs& a);
void quick_gelu_run(const Op& o, const OpArgs& a);
// pose.cpp
void pose_output_run(const Op& o, const OpArgs& a);
size_t pose_unit_floats(const Op& o, int buf, size_t rows, size_t g);
// text.cpp
void text_input_run(const Op& o, const OpArgs& a);
void fusion_text_run(const Op& o, const OpArgs& a);
void clip_embed_run(const Op& o, const OpArgs& a);
void clip_gather_run(const Op& o, const OpArgs& a);

}  // namespace imutext::plan::ops
