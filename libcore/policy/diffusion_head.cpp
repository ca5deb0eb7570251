// DDPM training loss and DDIM sampling around the conditional U-Net.
#include "libcore/policy/diffusion_head.hpp"

#include "libcore/base/error.hpp"

namespace histpol::policy {

UnetOptions unet_options(const PolicyConfig& c) {
  // Both U-Net widths (hidden / 2, hidden) need whole GroupNorm groups of 8.
  if (c.diffusion_hidden < 16 || c.diffusion_hidden % 16 != 0)
    throw Error("config key 'diffusion_hidden' must be a positive multiple of 16 (got " + std::to_string(c.diffusion_hidden) + ")",
                ErrorContext{{}, {}, "diffusion_hidden", "the U-Net's widths are diffusion_hidden / 2 and diffusion_hidden, in GroupNorm groups of 8"});
  UnetOptions o;
  o.input_dim = c.action_dim;
  o.global_cond_dim = c.d_model;
  o.down_dims = {c.diffusion_hidden / 2, c.diffusion_hidden};
  o.step_embed_dim = c.diffusion_hidden / 2;
  return o;
}

DiffusionHead::DiffusionHead(const PolicyConfig& c)
    : unet(unet_options(c)),
      schedule_(c.diffusion_train_steps),
      horizon_(c.horizon),
      action_dim_(c.action_dim),
      inference_steps_(c.diffusion_inference_steps) {
  register_module("model", unet);
}

Var DiffusionHead::predict_noise(const Var& x_t, const std::vector<int>& t, const Var& cond) const {
  // The U-Net convolves over the horizon: channels first, [B, A, H].
  return ag::transpose(unet.forward(ag::transpose(x_t, 1, 2), t, cond), 1, 2);
}

Var DiffusionHead::loss(const Var& cond, const ag::Tensor& actions, uint64_t seed) const {
  const int64_t B = actions.size(0);
  const std::vector<int> t = uniform_timesteps(B, schedule_.train_steps(), seed);
  const ag::Tensor noise = gaussian_noise(actions.shape(), seed ^ 0xA5A5A5A55A5A5A5Aull, actions.dtype());
  const ag::Tensor x_t = schedule_.add_noise(actions, noise, t);
  return ag::mse_loss(predict_noise(Var(x_t), t, cond), Var(noise));
}

ag::Tensor DiffusionHead::sample(const Var& cond, uint64_t seed) const {
  ag::NoGradGuard no_grad;
  const int64_t B = cond.size(0);
  const ag::Tensor x_T = gaussian_noise({B, horizon_, action_dim_}, seed, cond.dtype());
  return schedule_.ddim_sample(x_T, inference_steps_, [&](const ag::Tensor& x, int t) {
    return predict_noise(Var(x), std::vector<int>(static_cast<size_t>(B), t), cond).data();
  });
}

}  // namespace histpol::policy
