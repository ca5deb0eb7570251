// The denoising probe: its per-level errors are the one-step x0 estimates computed by hand, a
// sample partnered with a copy of itself reads the same with either condition, and the probe
// refuses batches it cannot measure.
#include "trainers/src/denoising_probe.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "libcore/base/error.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/policy/policy.hpp"
#include "tests/libcore/policy/policy_fixtures.hpp"

namespace histpol::trainers {
namespace {

using policy::test::ambiguous_observation;
using policy::test::small_config;

dataset::Sample with_actions(dataset::Sample s, const policy::PolicyConfig& c, float offset) {
  s.actions.assign(static_cast<size_t>(c.horizon) * 10, 0.f);
  for (int h = 0; h < c.horizon; ++h)
    for (int k = 0; k < 10; ++k) s.actions[static_cast<size_t>(h) * 10 + k] = std::clamp(offset + 0.05f * h - 0.03f * k, -1.f, 1.f);
  return s;
}

struct Probed {
  policy::PolicyConfig config = small_config("hist-dp", 8);
  std::unique_ptr<policy::Policy> model;
  const policy::DiffusionPolicy& diffusion() const { return dynamic_cast<const policy::DiffusionPolicy&>(*model); }
  Probed() {
    nn::manual_seed(3);
    model = policy::make_policy(config);
    model->eval();
  }
};

TEST(DenoisingProbe, LevelErrorsAreTheOneStepX0EstimatesByHand) {
  const Probed p;
  const dataset::Normalization norm;
  const dataset::Sample left = with_actions(ambiguous_observation(p.config, -1, 12), p.config, -0.4f);
  const dataset::Sample right = with_actions(ambiguous_observation(p.config, +1, 15), p.config, 0.3f);
  const policy::Batch batch = policy::collate({left, right}, p.config, true);
  DenoisingProbe probe(p.diffusion(), norm);
  probe.add(batch, policy::collate({right, left}, p.config, false), 77);
  const auto levels = probe.levels();
  const int T = p.diffusion().head.schedule().train_steps();
  ASSERT_GE(levels.size(), 5u);
  EXPECT_EQ(levels.front().timestep, 0);
  EXPECT_EQ(levels.back().timestep, T - 1);

  // By hand at the middle level, own condition: x0 = (x_t - sqrt(1 - abar) eps) / sqrt(abar).
  ag::NoGradGuard no_grad;
  const size_t level = levels.size() / 2;
  const int t = levels[level].timestep;
  const auto& schedule = p.diffusion().head.schedule();
  const ag::Tensor noise = policy::gaussian_noise(batch.actions.shape(), 77 + level, batch.actions.dtype());
  const ag::Tensor x_t = schedule.add_noise(batch.actions, noise, {t, t});
  const ag::Tensor eps = p.diffusion().head.predict_noise(ag::Var(x_t), {t, t}, p.diffusion().condition(batch)).data();
  const double a = schedule.alphas_cumprod()[static_cast<size_t>(t)];
  const int64_t H = p.config.horizon;
  double sum = 0;
  for (int64_t i = 0; i < 2 * H; ++i) {
    double x0[10], target[10];
    for (int k = 0; k < 10; ++k) {
      x0[k] = std::clamp((x_t.data<float>()[i * 10 + k] - std::sqrt(1 - a) * eps.data<float>()[i * 10 + k]) / std::sqrt(a), -1.0, 1.0);
      target[k] = batch.actions.data<float>()[i * 10 + k];
    }
    norm.denormalize_action(x0);
    norm.denormalize_action(target);
    sum += std::hypot(x0[0] - target[0], x0[1] - target[1], x0[2] - target[2]);
  }
  EXPECT_NEAR(levels[level].own_condition_xyz_m, sum / static_cast<double>(2 * H), 1e-5);
  // The two samples' conditions differ (their histories do), so swapping them changes the estimate.
  EXPECT_NE(levels[level].own_condition_xyz_m, levels[level].other_condition_xyz_m);
  // At t = 0 there is almost no noise: the estimate is the target to within the denoiser's
  // (untrained) error scaled by sqrt(1 - abar_0) / sqrt(abar_0), a few millimetres at most.
  EXPECT_LT(levels.front().own_condition_xyz_m, 0.05);
  EXPECT_GT(levels.back().own_condition_xyz_m, levels.front().own_condition_xyz_m);
  const auto j = DenoisingProbe::to_json(levels);
  ASSERT_EQ(j.size(), levels.size());
  EXPECT_EQ(j[0].at("timestep"), 0);
}

TEST(DenoisingProbe, ACopyOfTheSampleAsItsPartnerReadsTheSame) {
  const Probed p;
  const dataset::Sample s = with_actions(ambiguous_observation(p.config, +1, 10), p.config, 0.1f);
  DenoisingProbe probe(p.diffusion(), dataset::Normalization{});
  probe.add(policy::collate({s, s, s}, p.config, true), policy::collate({s, s, s}, p.config, false), 5);
  for (const auto& l : probe.levels()) EXPECT_DOUBLE_EQ(l.own_condition_xyz_m, l.other_condition_xyz_m) << l.timestep;
}

TEST(DenoisingProbe, RefusesABatchWithoutTargetsOrWithoutAPartnerForEachSample) {
  const Probed p;
  const dataset::Sample s = with_actions(ambiguous_observation(p.config, +1, 10), p.config, 0.1f);
  DenoisingProbe probe(p.diffusion(), dataset::Normalization{});
  EXPECT_THROW(probe.add(policy::collate({s, s}, p.config, true), policy::collate({s}, p.config, false), 1), Error);
  EXPECT_THROW(probe.add(policy::collate({s, s}, p.config, false), policy::collate({s, s}, p.config, false), 1), Error);
}

}  // namespace
}  // namespace histpol::trainers
