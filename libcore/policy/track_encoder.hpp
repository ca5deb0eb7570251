// The track encoder (paper Sec. III-C, Fig. 3 right): each unbounded point track becomes one
// token, and an object's K track tokens average into one object token.
//   patches [T, n, 3P] -> shared patch MLP -> + sinusoidal position of the patch index
//   -> one learnable query cross-attends over the patches (multi-head, padding mask)
//   -> pre-norm FFN with a residual -> LayerNorm: the track token [T, dim].
// The cross-attention uses the collapsed form (nn::AttentionPool): the key projection folds into
// one vector per head and values are averaged before projection, so a step costs O(n d) per
// track instead of O(n d^2) (performance-notes.md). Parameter names follow PyTorch modules:
// patch_mlp.0.weight, pool.query, pool.attn.in_proj_weight, ffn.0.weight, norm_ffn.weight, norm.weight.
#pragma once

#include "libcore/nn/attention_pool.hpp"
#include "libcore/nn/layers.hpp"
#include "libcore/policy/policy_config.hpp"

namespace histpol::policy {

using ag::Var;

class TrackEncoder : public nn::Module {
 public:
  explicit TrackEncoder(const TrackEncoderConfig& config);
  // patches [T, n, 3P], key_padding_mask [T, n] u8 (1 = padding) -> track tokens [T, dim].
  Var forward(const Var& patches, const ag::Tensor& key_padding_mask) const;
  // The part after the cross-attention (FFN with residual, LayerNorm): pooled [T, dim] -> tokens.
  Var tail(const Var& pooled) const;
  // Object tokens: the mean over each object's K track tokens, [B*N*K, dim] -> [B, N, dim].
  static Var object_tokens(const Var& track_tokens, int64_t batch, int64_t objects, int64_t points);

  nn::MLP patch_mlp;
  nn::AttentionPool pool;
  nn::LayerNorm norm_ffn;
  nn::MLP ffn;
  nn::LayerNorm norm;

 private:
  TrackEncoderConfig config_;
};

}  // namespace histpol::policy
