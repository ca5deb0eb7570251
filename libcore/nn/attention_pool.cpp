// The collapsed cross-attention of AttentionPool, built from the fused attention_pool op.
#include "libcore/nn/attention_pool.hpp"

#include <cmath>

#include "libcore/nn/init.hpp"

namespace histpol::nn {

AttentionPool::AttentionPool(int64_t dim, int64_t num_heads) : attn(dim, num_heads) {
  register_parameter("query", query, init::normal({dim}, 0.0, 0.02));
  register_module("attn", attn);
}

Var AttentionPool::forward(const Var& x, const Tensor& key_padding_mask) const {
  const int64_t d = attn.embed_dim(), H = attn.num_heads(), dh = d / H;
  if (x.ndim() != 3 || x.size(2) != d) {
    throw Error("AttentionPool: input " + ag::shape_str(x.shape()) + " must be [T, n, " +
                std::to_string(d) + "]");
  }
  const int64_t T = x.size(0);
  const Var& w = attn.in_proj_weight;
  const Var& b = attn.in_proj_bias;
  const bool has_bias = b.defined();
  // q = W_q query + b_q, once per step (the query is shared by every set).
  Var q = ag::linear(ag::reshape(query, {1, d}), ag::slice(w, 0, 0, d),
                     has_bias ? ag::slice(b, 0, 0, d) : Var());
  // u_h = W_k,h^T q_h: [H, 1, dh] @ [H, dh, d] -> [H, d].
  Var u = ag::reshape(ag::matmul(ag::reshape(q, {H, 1, dh}),
                                 ag::reshape(ag::slice(w, 0, d, 2 * d), {H, dh, d})),
                      {H, d});
  Var z = ag::attention_pool(x, u, key_padding_mask, 1.0 / std::sqrt(static_cast<double>(dh)));
  // out[t, h] = W_v,h z[t, h] + b_v,h: per head, [T, d] @ [d, dh].
  Var wv_t = ag::transpose(ag::reshape(ag::slice(w, 0, 2 * d, 3 * d), {H, dh, d}), 1, 2);
  Var v = ag::matmul(ag::permute(z, {1, 0, 2}), wv_t);  // [H, T, dh]
  v = ag::reshape(ag::permute(v, {1, 0, 2}), {T, d});
  if (has_bias) v = v + ag::slice(b, 0, 2 * d, 3 * d);
  return attn.out_proj.forward(v);
}

}  // namespace histpol::nn
