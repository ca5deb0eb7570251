// HistACT / ACT: transformer encoder-decoder over observation and object tokens, with ACT's
// optional CVAE style latent.
#include "libcore/policy/act_policy.hpp"

#include "libcore/base/error.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/nn/positional.hpp"
#include "libcore/policy/diffusion_schedule.hpp"

namespace histpol::policy {

namespace {
// Decorrelates the latent's sampling noise from the other users of the step seed.
constexpr uint64_t kLatentNoiseSalt = 0x5DEECE66D1234567ull;
constexpr uint64_t kPriorSampleSalt = 0x2545F4914F6CDD1Dull;
}  // namespace

ActStyleEncoder::ActStyleEncoder(const PolicyConfig& c)
    : action_proj(c.action_dim, c.d_model),
      proprio_proj(c.proprio_dim, c.d_model),
      encoder(transformer_layer_options(c), c.act_cvae_layers),
      latent_proj(c.d_model, 2 * c.act_latent_dim),
      config_(c) {
  register_parameter("cls_embed", cls_embed, nn::init::normal({1, 1, c.d_model}, 0.0, 0.02));
  register_module("action_proj", action_proj);
  register_module("proprio_proj", proprio_proj);
  register_module("encoder", encoder);
  register_module("latent_proj", latent_proj);
}

ActStyleEncoder::Posterior ActStyleEncoder::forward(const Var& proprio, const Var& actions) const {
  const int64_t B = actions.size(0), H = actions.size(1), d = config_.d_model, Z = config_.act_latent_dim;
  const Var cls = ag::expand(cls_embed, {B, 1, d});
  const Var p = ag::reshape(proprio_proj.forward(proprio), {B, 1, d});
  const Var a = action_proj.forward(actions);  // [B, H, d]
  const Var positions(nn::sinusoidal_encoding_1d(H + 2, d, actions.dtype()).reshape({1, H + 2, d}));
  const Var x = ag::concat({cls, p, a}, 1) + positions;
  const Var summary = ag::reshape(ag::slice(encoder.forward(x), 1, 0, 1), {B, d});
  const Var stats = latent_proj.forward(summary);  // [B, 2Z]
  return {ag::slice(stats, 1, 0, Z), ag::slice(stats, 1, Z, 2 * Z)};
}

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
  if (c.act_latent_dim > 0) {
    style_encoder = std::make_unique<ActStyleEncoder>(c);
    register_module("cvae", *style_encoder);
    latent_out_proj = std::make_unique<nn::Linear>(c.act_latent_dim, c.d_model);
    register_module("latent_out_proj", *latent_out_proj);
  }
  if (c.act_object_anchors) {
    anchor = std::make_unique<ObjectAnchor>(c.d_model);
    register_module("anchor", *anchor);
  }
}

Var ActPolicy::forward(const Batch& b, const Var& latent, Var* anchor_weights) const {
  Tokens t = obs.forward(b);
  if (latent_out_proj) {
    const Var z = latent.defined() ? latent : Var(ag::Tensor::zeros({b.size, config_.act_latent_dim}, t.tokens.dtype()));
    const Var token = ag::reshape(latent_out_proj->forward(z), {b.size, 1, config_.d_model});
    t.tokens = ag::concat({token, t.tokens}, 1);
    t.padding = widen_padding(t.padding, 1, 0);  // the latent token never pads
  }
  const Var memory = encoder.forward(t.tokens, t.padding);
  const Var queries = ag::expand(ag::reshape(query_embed, {1, config_.horizon, config_.d_model}),
                                 {b.size, config_.horizon, config_.d_model});
  const Var decoded = decoder.forward(queries, memory, false, ag::Tensor(), t.padding);
  const Var actions = action_head.forward(decoded);
  if (!anchor) return actions;
  // The object tokens end the sequence (the latent token, if any, is prepended).
  const int64_t L = memory.size(1), N = config_.num_objects;
  const Var weights = anchor->weights(decoded, ag::slice(memory, 1, L - N, L));
  if (anchor_weights) *anchor_weights = weights;
  const Var xyz = ObjectAnchor::anchor_of(weights, Var(b.object_position));  // [B, H, 3]
  const Var rest(ag::Tensor::zeros({b.size, config_.horizon, config_.action_dim - 3}, xyz.dtype()));
  return actions + ag::concat({xyz, rest}, 2);
}

Var ActPolicy::kl_to_standard_normal(const ActStyleEncoder::Posterior& q) {
  // KL = -1/2 sum(1 + log_var - mean^2 - exp(log_var)), per sample.
  const Var per_dim = ag::exp(q.log_var) + q.mean * q.mean - q.log_var - 1.0;
  return ag::mean(ag::sum(per_dim, 1)) * 0.5;
}

Var ActPolicy::loss(const Batch& b) const {
  const Var target(b.actions);
  if (!style_encoder) return ag::l1_loss(forward(b), target);
  const ActStyleEncoder::Posterior q = style_encoder->forward(proprio_input(config_, b), target);
  const ag::Tensor eps = gaussian_noise(q.mean.shape(), b.seed ^ kLatentNoiseSalt, q.mean.dtype());
  const Var z = q.mean + ag::exp(q.log_var * 0.5) * Var(eps);
  return ag::l1_loss(forward(b, z), target) + kl_to_standard_normal(q) * config_.act_kl_weight;
}

Var ActPolicy::inference_latent(const Batch& b) const {
  if (!latent_out_proj || config_.act_latent_inference == "zero") return Var();
  // One draw per rollout: every sample of the batch and every query with this episode seed.
  const ag::Tensor one = gaussian_noise({1, config_.act_latent_dim}, b.episode_seed ^ kPriorSampleSalt, ag::DType::kF32);
  return ag::expand(Var(one), {b.size, config_.act_latent_dim});
}

ag::Tensor ActPolicy::predict(const Batch& b, uint64_t) const {
  ag::NoGradGuard no_grad;
  return forward(b, inference_latent(b)).data();
}

ag::Tensor ActPolicy::anchor_weights(const Batch& b) const {
  if (!anchor) throw Error("this HistACT has no object anchors (policy.act_object_anchors is false)");
  ag::NoGradGuard no_grad;
  Var weights;
  forward(b, inference_latent(b), &weights);
  return weights.data();
}

}  // namespace histpol::policy
