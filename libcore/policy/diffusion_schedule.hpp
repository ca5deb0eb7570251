// The noise schedule and samplers of the diffusion action head (Ho et al. 2020 DDPM training,
// Song et al. 2021 DDIM sampling), matching diffusers' DDPMScheduler / DDIMScheduler as RISE and
// Diffusion Policy configure them (reference 1.4): squaredcos_cap_v2 betas, epsilon prediction,
// clip_sample to [-1, 1], set_alpha_to_one, steps_offset 0, eta 0.
#pragma once

#include <algorithm>
#include <cstdint>
#include <functional>
#include <vector>

#include "libcore/autograd/tensor.hpp"

namespace histpol::policy {

// The clean sample a noise prediction implies, x0 = (x_t - sqrt(1 - abar) eps) / sqrt(abar),
// clipped to the action range [-1, 1] (clip_sample), given sqrt(abar) and sqrt(1 - abar).
inline double estimate_x0(double x_t, double eps, double sqrt_abar, double sqrt_one_minus_abar) {
  return std::clamp((x_t - sqrt_one_minus_abar * eps) / sqrt_abar, -1.0, 1.0);
}

class NoiseSchedule {
 public:
  // squaredcos_cap_v2 (Nichol & Dhariwal 2021, Eq. 17): alpha_bar(s) = cos^2((s + 0.008) / 1.008
  // * pi / 2), beta_i = min(1 - alpha_bar((i + 1) / T) / alpha_bar(i / T), 0.999).
  explicit NoiseSchedule(int train_steps);
  int train_steps() const { return static_cast<int>(betas_.size()); }
  const std::vector<double>& betas() const { return betas_; }
  const std::vector<double>& alphas_cumprod() const { return alphas_cumprod_; }

  // x_t = sqrt(abar_t) x0 + sqrt(1 - abar_t) noise, per sample: x0 and noise [B, ...], t [B].
  ag::Tensor add_noise(const ag::Tensor& x0, const ag::Tensor& noise, const std::vector<int>& t) const;

  // DDIM's timesteps for `steps` inference steps, descending: (i * (T / steps)) for i < steps.
  std::vector<int> ddim_timesteps(int steps) const;
  // One deterministic DDIM step (eta 0) from x_t at t to t_prev (< 0: alpha_bar = 1, the end),
  // given the predicted noise. x0 is estimated and clipped to [-1, 1] (clip_sample).
  ag::Tensor ddim_step(const ag::Tensor& x_t, const ag::Tensor& eps, int t, int t_prev) const;
  // The full DDIM loop from x_T: eps_fn(x_t, t) predicts the noise at timestep t.
  ag::Tensor ddim_sample(ag::Tensor x_T, int steps, const std::function<ag::Tensor(const ag::Tensor&, int)>& eps_fn) const;

 private:
  std::vector<double> betas_, alphas_cumprod_;
};

// Reproducible sampling noise: a counter-based generator, so the draw for (seed, i) does not
// depend on the thread count or on how many numbers were drawn before.
ag::Tensor gaussian_noise(ag::Shape shape, uint64_t seed, ag::DType dtype = ag::DType::kF32);
// B timesteps uniform in [0, T).
std::vector<int> uniform_timesteps(int64_t batch, int train_steps, uint64_t seed);

}  // namespace histpol::policy
