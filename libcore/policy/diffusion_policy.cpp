// HistDP / DP / HistRISE / RISE: tokens -> transformer -> readout -> diffusion head.
#include "libcore/policy/diffusion_policy.hpp"

#include "libcore/base/error.hpp"
#include "libcore/nn/init.hpp"

namespace histpol::policy {

DiffusionPolicy::DiffusionPolicy(const PolicyConfig& c)
    : Policy(c), obs(c), encoder(transformer_layer_options(c), c.encoder_layers), head(c) {
  if (!c.uses_diffusion()) throw Error("DiffusionPolicy: '" + c.policy + "' is not a diffusion policy");
  register_module("obs", obs);
  register_parameter("readout", readout, nn::init::normal({1, 1, c.d_model}, 0.0, 0.02));
  register_module("encoder", encoder);
  register_module("head", head);
}

Var DiffusionPolicy::condition(const Batch& b) const {
  const Tokens t = obs.forward(b);
  const int64_t B = b.size, d = config_.d_model;
  const Var x = ag::concat({ag::expand(readout, {B, 1, d}), t.tokens}, 1);
  const ag::Tensor padding = widen_padding(t.padding, 1, 0);  // the readout token never pads
  return ag::reshape(ag::slice(encoder.forward(x, padding), 1, 0, 1), {B, d});
}

Var DiffusionPolicy::loss(const Batch& b) const {
  if (!b.actions.defined()) throw Error("DiffusionPolicy::loss: the batch has no action targets");
  return head.loss(condition(b), b.actions, b.seed);
}

ag::Tensor DiffusionPolicy::predict(const Batch& b, uint64_t seed) const {
  ag::NoGradGuard no_grad;
  return head.sample(condition(b), seed);
}

}  // namespace histpol::policy
