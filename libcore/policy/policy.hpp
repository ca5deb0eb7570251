// A visuomotor policy: a module with a training loss and an action-chunk predictor over
// batches (policy/batch.hpp). make_policy builds any of the six from a config.
#pragma once

#include <memory>

#include "libcore/nn/module.hpp"
#include "libcore/nn/transformer.hpp"
#include "libcore/policy/batch.hpp"
#include "libcore/policy/policy_config.hpp"

namespace histpol::policy {

using ag::Var;

class TrackEncoder;

class Policy : public nn::Module {
 public:
  explicit Policy(const PolicyConfig& config) : config_(config) {}
  const PolicyConfig& config() const { return config_; }
  // The one inference-only setting a deploy may override on a loaded model (it changes no weight;
  // policy::override_act_latent): ACT's latent at inference, "zero" or "sample".
  void set_act_latent_inference(const std::string& mode) { config_.act_latent_inference = mode; }
  // The training objective on a batch with targets (a scalar).
  virtual Var loss(const Batch& batch) const = 0;
  // Normalised action chunks [B, horizon, 10]. Runs without a graph; `seed` fixes any sampling
  // noise (diffusion), so a prediction is reproducible.
  virtual ag::Tensor predict(const Batch& batch, uint64_t seed) const = 0;
  // The track encoder of a history-aware policy (nullptr otherwise), for streaming inference.
  virtual const TrackEncoder* track_encoder() const { return nullptr; }

 protected:
  PolicyConfig config_;
};

// The transformer layers every policy's backbone uses: ReLU, post-norm (ACT's and RISE's DETR
// transformer), with the config's width, heads, FFN and dropout.
nn::TransformerLayerOptions transformer_layer_options(const PolicyConfig& config);

// Weights are drawn from nn's construction RNG (seed it with nn::manual_seed first).
std::unique_ptr<Policy> make_policy(const PolicyConfig& config);

}  // namespace histpol::policy
