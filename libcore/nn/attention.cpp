// Multi-head attention: input projections, the fused attention op, output projection.
#include "libcore/nn/attention.hpp"

#include "libcore/nn/init.hpp"

namespace histpol::nn {

MultiheadAttention::MultiheadAttention(int64_t embed_dim, int64_t num_heads, bool bias,
                                       double dropout)
    : out_proj(embed_dim, embed_dim, bias), embed_dim_(embed_dim), num_heads_(num_heads) {
  set_dropout(dropout);
  if (num_heads <= 0 || embed_dim % num_heads != 0) {
    throw Error("MultiheadAttention: embed_dim " + std::to_string(embed_dim) +
                " is not divisible by num_heads " + std::to_string(num_heads));
  }
  // torch: xavier_uniform_ on in_proj_weight, zeros for both biases.
  register_parameter("in_proj_weight", in_proj_weight,
                     init::xavier_uniform({3 * embed_dim, embed_dim}, embed_dim, 3 * embed_dim));
  if (bias) register_parameter("in_proj_bias", in_proj_bias, init::constant({3 * embed_dim}, 0.0));
  register_module("out_proj", out_proj);
  if (bias) {
    out_proj.bias.data().fill(0.0);
  }
}

void MultiheadAttention::set_dropout(double p) {
  if (!(p >= 0 && p < 1)) throw Error("MultiheadAttention: dropout must be in [0, 1)");
  dropout_ = p;
}

Var MultiheadAttention::forward(const Var& query, const Var& key, const Var& value,
                                const Tensor& key_padding_mask, bool causal) const {
  const int64_t d = embed_dim_, H = num_heads_, dh = d / H;
  if (query.ndim() != 3 || query.size(2) != d || key.ndim() != 3 || key.size(2) != d ||
      value.shape() != key.shape() || key.size(0) != query.size(0)) {
    throw Error("MultiheadAttention: query " + ag::shape_str(query.shape()) + ", key " +
                ag::shape_str(key.shape()) + ", value " + ag::shape_str(value.shape()) +
                " must be [B, L, " + std::to_string(d) + "]");
  }
  auto rows = [&](int64_t begin, int64_t end) {  // a slice of the packed projection
    return std::pair<Var, Var>{
        ag::slice(in_proj_weight, 0, begin * d, end * d),
        in_proj_bias.defined() ? ag::slice(in_proj_bias, 0, begin * d, end * d) : Var()};
  };
  const bool self_attention = query.data().raw() == key.data().raw() &&
                              key.data().raw() == value.data().raw() &&
                              query.node() == key.node() && key.node() == value.node();
  // Seeds are drawn only when dropout is active, so eval mode and p = 0 leave the stream alone.
  const double p = is_training() ? dropout_ : 0.0;
  const uint64_t seed = p > 0 ? ag::next_seed() : 0;
  Var o;
  if (self_attention) {
    // One GEMM for all three projections; heads are read in place from the packed result.
    Var qkv = ag::linear(query, in_proj_weight, in_proj_bias);
    o = ag::multi_head_attention(qkv, 0, qkv, d, qkv, 2 * d, H, dh, key_padding_mask, causal,
                                 0.0, p, seed);
  } else {
    auto [wq, bq] = rows(0, 1);
    Var q = ag::linear(query, wq, bq);
    if (key.data().raw() == value.data().raw() && key.node() == value.node()) {
      auto [wkv, bkv] = rows(1, 3);
      Var kv = ag::linear(key, wkv, bkv);
      o = ag::multi_head_attention(q, 0, kv, 0, kv, d, H, dh, key_padding_mask, causal, 0.0, p,
                                   seed);
    } else {
      auto [wk, bk] = rows(1, 2);
      auto [wv, bv] = rows(2, 3);
      o = ag::multi_head_attention(q, 0, ag::linear(key, wk, bk), 0, ag::linear(value, wv, bv), 0,
                                   H, dh, key_padding_mask, causal, 0.0, p, seed);
    }
  }
  return out_proj.forward(o);
}

}  // namespace histpol::nn
