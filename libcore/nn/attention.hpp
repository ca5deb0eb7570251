// Multi-head attention with torch.nn.MultiheadAttention's parameters and names (in_proj_weight
// [3d, d], in_proj_bias [3d], out_proj.weight/bias) and batch_first=True tensors [B, L, d].
#pragma once

#include "libcore/nn/layers.hpp"

namespace histpol::nn {

class MultiheadAttention : public Module {
 public:
  // dropout: torch's attention-probability dropout, applied in training mode only (see
  // ag::multi_head_attention: a counter-based mask, the same for any thread count; each forward
  // draws its seed from ag::next_seed()).
  MultiheadAttention(int64_t embed_dim, int64_t num_heads, bool bias = true, double dropout = 0.0);

  // query [B, Lq, d], key and value [B, Lk, d]. key_padding_mask [B, Lk] uint8 (nonzero =
  // ignore that key) may be undefined; causal hides keys after each query position. Passing the
  // same Var as query, key and value takes the fused self-attention path (one projection GEMM).
  Var forward(const Var& query, const Var& key, const Var& value,
              const Tensor& key_padding_mask = Tensor(), bool causal = false) const;

  int64_t embed_dim() const { return embed_dim_; }
  int64_t num_heads() const { return num_heads_; }
  double dropout() const { return dropout_; }
  void set_dropout(double p);

  Var in_proj_weight, in_proj_bias;
  Linear out_proj;

 private:
  int64_t embed_dim_, num_heads_;
  double dropout_ = 0.0;
};

}  // namespace histpol::nn
