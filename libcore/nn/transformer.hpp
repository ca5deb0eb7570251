// Transformer encoder and decoder layers and stacks, named and ordered as torch.nn's
// (batch_first=True): self_attn, multihead_attn, linear1, linear2, norm1..3, layers.N, norm.
#pragma once

#include <memory>
#include <vector>

#include "libcore/nn/attention.hpp"

namespace histpol::nn {

struct TransformerLayerOptions {
  int64_t d_model = 256;
  int64_t nhead = 8;
  int64_t dim_feedforward = 2048;  // torch's default
  double dropout = 0.1;            // on the attention and feed-forward outputs
  Activation activation = Activation::kRelu;
  bool norm_first = false;  // false: post-norm (torch's default); true: pre-norm
  double layer_norm_eps = 1e-5;
  // Dropout on the attention probabilities (MultiheadAttention's dropout). torch's layers use
  // `dropout` here too; set attention_dropout = dropout for that. 0 keeps the attention exact.
  double attention_dropout = 0.0;
};

class TransformerEncoderLayer : public Module {
 public:
  explicit TransformerEncoderLayer(const TransformerLayerOptions& options);
  // x [B, L, d]; key_padding_mask [B, L] uint8, nonzero = padding (may be undefined).
  Var forward(const Var& x, const Tensor& key_padding_mask = Tensor(), bool causal = false) const;

  MultiheadAttention self_attn;
  Linear linear1, linear2;
  LayerNorm norm1, norm2;

 private:
  Var feed_forward(const Var& x) const;
  TransformerLayerOptions options_;
};

class TransformerDecoderLayer : public Module {
 public:
  explicit TransformerDecoderLayer(const TransformerLayerOptions& options);
  // tgt [B, Lt, d] attends to itself (causal if tgt_causal) and to memory [B, Lm, d].
  Var forward(const Var& tgt, const Var& memory, bool tgt_causal = false,
              const Tensor& tgt_key_padding_mask = Tensor(),
              const Tensor& memory_key_padding_mask = Tensor()) const;

  MultiheadAttention self_attn, multihead_attn;
  Linear linear1, linear2;
  LayerNorm norm1, norm2, norm3;

 private:
  TransformerLayerOptions options_;
};

// A stack of encoder layers ("layers.0" ...) with an optional final LayerNorm ("norm"), as
// torch.nn.TransformerEncoder(layer, num_layers, norm).
class TransformerEncoder : public Module {
 public:
  TransformerEncoder(const TransformerLayerOptions& options, int64_t num_layers,
                     bool final_norm = false);
  Var forward(const Var& x, const Tensor& key_padding_mask = Tensor(), bool causal = false) const;

  std::vector<std::unique_ptr<TransformerEncoderLayer>> layers;
  std::unique_ptr<LayerNorm> norm;
};

class TransformerDecoder : public Module {
 public:
  TransformerDecoder(const TransformerLayerOptions& options, int64_t num_layers,
                     bool final_norm = false);
  Var forward(const Var& tgt, const Var& memory, bool tgt_causal = false,
              const Tensor& tgt_key_padding_mask = Tensor(),
              const Tensor& memory_key_padding_mask = Tensor()) const;

  std::vector<std::unique_ptr<TransformerDecoderLayer>> layers;
  std::unique_ptr<LayerNorm> norm;
};

}  // namespace histpol::nn
