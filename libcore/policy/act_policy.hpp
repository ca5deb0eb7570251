// HistACT and ACT (paper Sec. IV; Zhao et al. 2023): the observation (and object) tokens go
// through a transformer encoder; a decoder turns `horizon` learned action queries into the
// action chunk, trained with an L1 loss. ACT's CVAE style latent is optional (act_latent_dim):
// off, the chunk regresses the demonstrations' median, which averages two ways of acting from
// the same observation; on, a latent token carries which way, and inference sets it to zero
// (ACT's) or to one prior draw per trial. With act_object_anchors the chunk's positions are
// offsets from a soft choice of object (object_anchor.hpp).
#pragma once

#include <memory>

#include "libcore/nn/transformer.hpp"
#include "libcore/policy/object_anchor.hpp"
#include "libcore/policy/observation_tokens.hpp"
#include "libcore/policy/policy.hpp"

namespace histpol::policy {

// ACT's CVAE encoder: [CLS, proprioception, target chunk] with 1D sinusoidal positions through
// a transformer encoder; the CLS output gives the latent's mean and log-variance.
class ActStyleEncoder : public nn::Module {
 public:
  explicit ActStyleEncoder(const PolicyConfig& config);
  struct Posterior {
    Var mean, log_var;  // [B, act_latent_dim] each
  };
  Posterior forward(const Var& proprio, const Var& actions) const;  // [B, 10], [B, horizon, 10]

  Var cls_embed;  // [1, 1, d_model]
  nn::Linear action_proj, proprio_proj;
  nn::TransformerEncoder encoder;
  nn::Linear latent_proj;  // d_model -> 2 * act_latent_dim

 private:
  PolicyConfig config_;
};

class ActPolicy : public Policy {
 public:
  explicit ActPolicy(const PolicyConfig& config);
  // L1 on the chunk, plus act_kl_weight * KL with the CVAE.
  Var loss(const Batch& batch) const override;
  // With the CVAE, z is 0 or, with act_latent_inference "sample", one prior draw per
  // batch.episode_seed.
  ag::Tensor predict(const Batch& batch, uint64_t seed) const override;
  // [B, horizon, 10]. `latent` [B, act_latent_dim] is the CVAE's z; undefined means z = 0.
  // Ignored without the CVAE. With act_object_anchors and `anchor_weights`, that receives each
  // query's choice of object, [B, horizon, N + 1] (the last: none).
  Var forward(const Batch& batch, const Var& latent = Var(), Var* anchor_weights = nullptr) const;
  // The choice of object behind predict()'s positions, [B, horizon, N + 1] (act_object_anchors
  // only; `histpol evaluate --anchors`).
  ag::Tensor anchor_weights(const Batch& batch) const;
  const TrackEncoder* track_encoder() const override { return obs.track_encoder.get(); }
  // KL(N(mean, exp(log_var)) || N(0, I)), summed over the latent and averaged over the batch.
  static Var kl_to_standard_normal(const ActStyleEncoder::Posterior& q);
  // The latent predict() uses: undefined (z = 0) or one prior draw per batch.episode_seed.
  Var inference_latent(const Batch& batch) const;

  ObservationTokens obs;
  nn::TransformerEncoder encoder;
  nn::TransformerDecoder decoder;
  Var query_embed;  // [horizon, d_model]
  nn::Linear action_head;
  std::unique_ptr<ActStyleEncoder> style_encoder;  // "cvae", with act_latent_dim > 0
  std::unique_ptr<nn::Linear> latent_out_proj;      // z -> its token
  std::unique_ptr<ObjectAnchor> anchor;             // act_object_anchors
};

}  // namespace histpol::policy
