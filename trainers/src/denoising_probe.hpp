// The denoising probe of `histpol evaluate --denoise`: how well a diffusion policy's head
// recovers the target chunk from one noisy copy of it, per noise level, once with each sample's
// own condition and once with a partner sample's (evaluate picks the sample half the split away,
// which lies in another episode, at another phase of the task). A head that ignores its condition (the readout
// token) predicts equally well with either, so the gap between the two columns is how much the
// observation and the history steer the denoiser at that noise level. Sampling starts at the
// highest levels, where only the condition can say which chunk to produce.
#pragma once

#include <vector>

#include <nlohmann/json.hpp>

#include "libcore/dataset/normalization.hpp"
#include "libcore/policy/diffusion_policy.hpp"

namespace histpol::trainers {

struct DenoiseLevel {
  int timestep = 0;
  double own_condition_xyz_m = 0;      // mean TCP position error of the one-step x0 estimate
  double other_condition_xyz_m = 0;    // the same with the partner sample's condition
};

class DenoisingProbe {
 public:
  DenoisingProbe(const policy::DiffusionPolicy& policy, const dataset::Normalization& normalization);
  // `batch` has action targets; `partners` holds one partner sample per sample of `batch`.
  void add(const policy::Batch& batch, const policy::Batch& partners, uint64_t seed);
  std::vector<DenoiseLevel> levels() const;

  static nlohmann::json to_json(const std::vector<DenoiseLevel>& levels);

 private:
  const policy::DiffusionPolicy& policy_;
  const dataset::Normalization& normalization_;
  std::vector<int> timesteps_;
  std::vector<double> own_sum_, other_sum_;
  int64_t chunk_steps_ = 0;
};

}  // namespace histpol::trainers
