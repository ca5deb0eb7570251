// The diffusion action head of HistDP / HistRISE / DP / RISE (reference 1.4): a denoiser
// (ConditionalUnet1D) conditioned on a global vector (the readout token), trained as DDPM with
// epsilon prediction and an MSE loss, sampled with DDIM (diffusion_schedule.hpp). All randomness
// comes from explicit seeds: Batch::seed in training, the predict seed at inference.
#pragma once

#include "libcore/policy/diffusion_schedule.hpp"
#include "libcore/policy/diffusion_unet.hpp"
#include "libcore/policy/policy_config.hpp"

namespace histpol::policy {

// The U-Net sizes a config implies: down dims (diffusion_hidden / 2, diffusion_hidden), step
// embedding diffusion_hidden / 2, global condition d_model (docs/policies.md, "The diffusion head").
UnetOptions unet_options(const PolicyConfig& config);

class DiffusionHead : public nn::Module {
 public:
  explicit DiffusionHead(const PolicyConfig& config);
  // cond [B, global_cond], actions [B, H, A] in [-1, 1] -> the mean squared noise error. The
  // timesteps and noise are drawn from `seed`.
  Var loss(const Var& cond, const ag::Tensor& actions, uint64_t seed) const;
  // DDIM from x_T ~ N(0, I) drawn from `seed`; runs without a graph. -> [B, H, A] in [-1, 1].
  ag::Tensor sample(const Var& cond, uint64_t seed) const;
  // The predicted noise for a noisy chunk x_t [B, H, A] at timesteps t: [B, H, A].
  Var predict_noise(const Var& x_t, const std::vector<int>& t, const Var& cond) const;
  const NoiseSchedule& schedule() const { return schedule_; }

  ConditionalUnet1D unet;  // "model"

 private:
  NoiseSchedule schedule_;
  int64_t horizon_, action_dim_;
  int inference_steps_;
};

}  // namespace histpol::policy
