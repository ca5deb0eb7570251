// One-step x0 estimates of a diffusion head at fixed noise levels, with and without the right condition.
#include "trainers/src/denoising_probe.hpp"

#include <algorithm>
#include <cmath>

#include "libcore/base/error.hpp"

namespace histpol::trainers {
namespace {

// Position error (m) of one chunk step: both 10-dim actions normalised.
double xyz_error(const float* pred, const float* target, const dataset::Normalization& norm) {
  double p[10], t[10];
  for (int c = 0; c < 10; ++c) p[c] = pred[c], t[c] = target[c];
  return norm.position_distance_m(p, t);
}

}  // namespace

DenoisingProbe::DenoisingProbe(const policy::DiffusionPolicy& policy, const dataset::Normalization& normalization)
    : policy_(policy), normalization_(normalization) {
  const int T = policy.head.schedule().train_steps();
  for (double f : {0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0}) timesteps_.push_back(std::min(T - 1, static_cast<int>(std::lround(f * (T - 1)))));
  timesteps_.erase(std::unique(timesteps_.begin(), timesteps_.end()), timesteps_.end());
  own_sum_.assign(timesteps_.size(), 0.0);
  other_sum_.assign(timesteps_.size(), 0.0);
}

void DenoisingProbe::add(const policy::Batch& batch, const policy::Batch& partners, uint64_t seed) {
  if (!batch.actions.defined()) throw Error("denoising probe: the batch has no action targets");
  if (partners.size != batch.size)
    throw Error("denoising probe: " + std::to_string(partners.size) + " partner samples for " + std::to_string(batch.size) + " samples");
  ag::NoGradGuard no_grad;
  const int64_t B = batch.size, H = batch.actions.size(1), A = batch.actions.size(2);
  const ag::Tensor own = policy_.condition(batch).data();
  const ag::Tensor other = policy_.condition(partners).data();
  const auto& schedule = policy_.head.schedule();
  for (size_t level = 0; level < timesteps_.size(); ++level) {
    const int t = timesteps_[level];
    const std::vector<int> ts(static_cast<size_t>(B), t);
    const ag::Tensor noise = policy::gaussian_noise(batch.actions.shape(), seed + level, batch.actions.dtype());
    const ag::Tensor x_t = schedule.add_noise(batch.actions, noise, ts);
    const double a = schedule.alphas_cumprod().at(static_cast<size_t>(t));
    for (int which = 0; which < 2; ++which) {
      const ag::Tensor eps = policy_.head.predict_noise(ag::Var(x_t), ts, ag::Var(which == 0 ? own : other)).data();
      std::vector<float> x0(static_cast<size_t>(H * A));
      double& sum = which == 0 ? own_sum_[level] : other_sum_[level];
      for (int64_t i = 0; i < B; ++i) {
        const float* xt = x_t.data<float>() + i * H * A;
        const float* e = eps.data<float>() + i * H * A;
        for (int64_t k = 0; k < H * A; ++k)  // DDIM's x0 estimate, clipped as the sampler clips it
          x0[static_cast<size_t>(k)] = static_cast<float>(policy::estimate_x0(xt[k], e[k], std::sqrt(a), std::sqrt(1.0 - a)));
        const float* target = batch.actions.data<float>() + i * H * A;
        for (int64_t h = 0; h < H; ++h) sum += xyz_error(x0.data() + h * A, target + h * A, normalization_);
      }
    }
  }
  chunk_steps_ += B * H;
}

std::vector<DenoiseLevel> DenoisingProbe::levels() const {
  std::vector<DenoiseLevel> out;
  const double n = chunk_steps_ > 0 ? static_cast<double>(chunk_steps_) : 1.0;
  for (size_t i = 0; i < timesteps_.size(); ++i) out.push_back({timesteps_[i], own_sum_[i] / n, other_sum_[i] / n});
  return out;
}

nlohmann::json DenoisingProbe::to_json(const std::vector<DenoiseLevel>& levels) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& l : levels)
    j.push_back({{"timestep", l.timestep}, {"own_condition_xyz_m", l.own_condition_xyz_m}, {"other_condition_xyz_m", l.other_condition_xyz_m}});
  return j;
}

}  // namespace histpol::trainers
