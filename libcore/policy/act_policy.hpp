// HistACT and ACT (paper Sec. IV; Zhao et al. 2023): the observation (and object) tokens go
// through a transformer encoder; a decoder turns `horizon` learned action queries into the
// action chunk, trained with an L1 loss. ACT's CVAE style latent is left out: at inference ACT
// sets it to zero, and single-operator demonstrations give it little to model.
#pragma once

#include "libcore/nn/transformer.hpp"
#include "libcore/policy/observation_tokens.hpp"
#include "libcore/policy/policy.hpp"

namespace histpol::policy {

class ActPolicy : public Policy {
 public:
  explicit ActPolicy(const PolicyConfig& config);
  Var loss(const Batch& batch) const override;
  ag::Tensor predict(const Batch& batch, uint64_t seed) const override;
  Var forward(const Batch& batch) const;  // [B, horizon, 10]
  const TrackEncoder* track_encoder() const override { return obs.track_encoder.get(); }

  ObservationTokens obs;
  nn::TransformerEncoder encoder;
  nn::TransformerDecoder decoder;
  Var query_embed;  // [horizon, d_model]
  nn::Linear action_head;
};

}  // namespace histpol::policy
