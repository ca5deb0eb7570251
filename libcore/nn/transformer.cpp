// Transformer layers: the residual wiring of torch.nn.TransformerEncoderLayer/DecoderLayer.
#include "libcore/nn/transformer.hpp"

namespace histpol::nn {

TransformerEncoderLayer::TransformerEncoderLayer(const TransformerLayerOptions& o)
    : self_attn(o.d_model, o.nhead, true, o.attention_dropout),
      linear1(o.d_model, o.dim_feedforward),
      linear2(o.dim_feedforward, o.d_model),
      norm1(o.d_model, o.layer_norm_eps),
      norm2(o.d_model, o.layer_norm_eps),
      options_(o) {
  register_module("self_attn", self_attn);
  register_module("linear1", linear1);
  register_module("linear2", linear2);
  register_module("norm1", norm1);
  register_module("norm2", norm2);
}

Var TransformerEncoderLayer::feed_forward(const Var& x) const {
  Var h = dropout(activate(linear1.forward(x), options_.activation), options_.dropout,
                  is_training());
  return dropout(linear2.forward(h), options_.dropout, is_training());
}

Var TransformerEncoderLayer::forward(const Var& x, const Tensor& mask, bool causal) const {
  const double p = options_.dropout;
  if (options_.norm_first) {
    Var n = norm1.forward(x);
    Var h = x + dropout(self_attn.forward(n, n, n, mask, causal), p, is_training());
    return h + feed_forward(norm2.forward(h));
  }
  Var h = norm1.forward(x + dropout(self_attn.forward(x, x, x, mask, causal), p, is_training()));
  return norm2.forward(h + feed_forward(h));
}

TransformerDecoderLayer::TransformerDecoderLayer(const TransformerLayerOptions& o)
    : self_attn(o.d_model, o.nhead, true, o.attention_dropout),
      multihead_attn(o.d_model, o.nhead, true, o.attention_dropout),
      linear1(o.d_model, o.dim_feedforward),
      linear2(o.dim_feedforward, o.d_model),
      norm1(o.d_model, o.layer_norm_eps),
      norm2(o.d_model, o.layer_norm_eps),
      norm3(o.d_model, o.layer_norm_eps),
      options_(o) {
  register_module("self_attn", self_attn);
  register_module("multihead_attn", multihead_attn);
  register_module("linear1", linear1);
  register_module("linear2", linear2);
  register_module("norm1", norm1);
  register_module("norm2", norm2);
  register_module("norm3", norm3);
}

Var TransformerDecoderLayer::forward(const Var& tgt, const Var& memory, bool tgt_causal,
                                     const Tensor& tgt_mask, const Tensor& memory_mask) const {
  const double p = options_.dropout;
  const bool t = is_training();
  auto ff = [&](const Var& x) {
    Var h = dropout(activate(linear1.forward(x), options_.activation), p, t);
    return dropout(linear2.forward(h), p, t);
  };
  if (options_.norm_first) {
    Var n1 = norm1.forward(tgt);
    Var x = tgt + dropout(self_attn.forward(n1, n1, n1, tgt_mask, tgt_causal), p, t);
    x = x + dropout(multihead_attn.forward(norm2.forward(x), memory, memory, memory_mask), p, t);
    return x + ff(norm3.forward(x));
  }
  Var x = norm1.forward(tgt + dropout(self_attn.forward(tgt, tgt, tgt, tgt_mask, tgt_causal), p, t));
  x = norm2.forward(x + dropout(multihead_attn.forward(x, memory, memory, memory_mask), p, t));
  return norm3.forward(x + ff(x));
}

TransformerEncoder::TransformerEncoder(const TransformerLayerOptions& options, int64_t num_layers,
                                       bool final_norm) {
  for (int64_t i = 0; i < num_layers; ++i) {
    layers.push_back(std::make_unique<TransformerEncoderLayer>(options));
    register_module("layers." + std::to_string(i), *layers.back());
  }
  if (final_norm) {
    norm = std::make_unique<LayerNorm>(options.d_model, options.layer_norm_eps);
    register_module("norm", *norm);
  }
}

Var TransformerEncoder::forward(const Var& x, const Tensor& mask, bool causal) const {
  Var h = x;
  for (const auto& layer : layers) h = layer->forward(h, mask, causal);
  return norm ? norm->forward(h) : h;
}

TransformerDecoder::TransformerDecoder(const TransformerLayerOptions& options, int64_t num_layers,
                                       bool final_norm) {
  for (int64_t i = 0; i < num_layers; ++i) {
    layers.push_back(std::make_unique<TransformerDecoderLayer>(options));
    register_module("layers." + std::to_string(i), *layers.back());
  }
  if (final_norm) {
    norm = std::make_unique<LayerNorm>(options.d_model, options.layer_norm_eps);
    register_module("norm", *norm);
  }
}

Var TransformerDecoder::forward(const Var& tgt, const Var& memory, bool tgt_causal,
                                const Tensor& tgt_mask, const Tensor& memory_mask) const {
  Var h = tgt;
  for (const auto& layer : layers) h = layer->forward(h, memory, tgt_causal, tgt_mask, memory_mask);
  return norm ? norm->forward(h) : h;
}

}  // namespace histpol::nn
