// HistDP / DP and HistRISE / RISE (paper Sec. IV "Implementations"; reference 1.4): the
// observation tokens (image grid or point-cloud cells, plus object track tokens for the hist-*
// policies) and one learned readout token go through a transformer encoder, and the readout's
// output conditions the diffusion action head. RISE's transformer is an encoder-decoder whose one
// decoder query reads the encoded cloud; the readout token of an encoder does the same job with
// one fewer attention block, and is what the paper describes for HistDP ("a Transformer fuses
// observation tokens with point-track tokens before ... the diffusion head").
#pragma once

#include "libcore/nn/transformer.hpp"
#include "libcore/policy/diffusion_head.hpp"
#include "libcore/policy/observation_tokens.hpp"
#include "libcore/policy/policy.hpp"

namespace histpol::policy {

class DiffusionPolicy : public Policy {
 public:
  explicit DiffusionPolicy(const PolicyConfig& config);
  Var loss(const Batch& batch) const override;
  ag::Tensor predict(const Batch& batch, uint64_t seed) const override;
  // The readout token after the transformer: the head's global condition, [B, d_model].
  Var condition(const Batch& batch) const;
  const TrackEncoder* track_encoder() const override { return obs.track_encoder.get(); }

  ObservationTokens obs;
  Var readout;  // [1, 1, d_model]
  nn::TransformerEncoder encoder;
  DiffusionHead head;
};

}  // namespace histpol::policy
