// AttentionPool: a learnable token cross-attends over a set of embeddings and returns one
// vector per set: the track encoder's pooling (paper Sec. 3.2, "a learnable token that directly
// cross-attends to the patch encodings"). It computes exactly
//   attn(query, x, x) with attn a torch.nn.MultiheadAttention,
// but in the collapsed form: the key projection folds into u_h = W_k,h^T q_h and values are
// averaged before the value projection, so K and V projections cost O(n d) instead of
// O(n d^2). The key bias cancels in the softmax, so its gradient is exactly zero (as in torch).
// Parameters: "query" [d] and "attn.*" with MultiheadAttention's names and layouts.
#pragma once

#include "libcore/nn/attention.hpp"

namespace histpol::nn {

class AttentionPool : public Module {
 public:
  AttentionPool(int64_t dim, int64_t num_heads);
  // x [T, n, d] -> [T, d]; key_padding_mask [T, n] uint8 (nonzero = ignore) may be undefined.
  Var forward(const Var& x, const Tensor& key_padding_mask = Tensor()) const;

  Var query;
  MultiheadAttention attn;
};

}  // namespace histpol::nn
