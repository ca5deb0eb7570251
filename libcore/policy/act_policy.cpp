// HistACT / ACT: transformer encoder-decoder over observation and object tokens.
#include "libcore/policy/act_policy.hpp"

#include "libcore/nn/init.hpp"

namespace histpol::policy {

ActPolicy::ActPolicy(const PolicyConfig& c)
    : Policy(c),
      obs(c),
      encoder(transformer_layer_options(c), c.encoder_layers),
      decoder(transformer_layer_options(c), c.decoder_layers),
      action_head(c.d_model, c.action_dim) {
  register_module("obs", obs);
  register_module("encoder", encoder);
  register_module("decoder", decoder);
  register_parameter("query_embed", query_embed, nn::init::normal({c.horizon, c.d_model}, 0.0, 0.02));
  register_module("action_head", action_head);
}

Var ActPolicy::forward(const Batch& b) const {
  const Tokens t = obs.forward(b);
  const Var memory = encoder.forward(t.tokens, t.padding);
  const Var queries = ag::expand(ag::reshape(query_embed, {1, config_.horizon, config_.d_model}),
                                 {b.size, config_.horizon, config_.d_model});
  return action_head.forward(decoder.forward(queries, memory, false, ag::Tensor(), t.padding));
}

Var ActPolicy::loss(const Batch& b) const { return ag::l1_loss(forward(b), Var(b.actions)); }

ag::Tensor ActPolicy::predict(const Batch& b, uint64_t) const {
  ag::NoGradGuard no_grad;
  return forward(b).data();
}

}  // namespace histpol::policy
