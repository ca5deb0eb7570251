// The diffusion head: the squaredcos_cap_v2 schedule against hand-computed values, DDIM's exact
// recovery of x0 from the true noise, reproducible noise, and a float64 Jacobian check of the
// conditional U-Net over its input, condition and every parameter.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "libcore/autograd/gradcheck.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/policy/diffusion_head.hpp"

namespace histpol::policy {
namespace {

ag::Var random_var(ag::Shape shape, uint32_t seed, double lo = -1, double hi = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> dist(lo, hi);
  std::vector<double> v(static_cast<size_t>(ag::shape_numel(shape)));
  for (double& x : v) x = dist(rng);
  return ag::Var(ag::Tensor::from_values(std::move(shape), v, ag::DType::kF64), true);
}

TEST(NoiseSchedule, SquaredCosCapV2MatchesHandComputedValues) {
  // alpha_bar(s) = cos^2((s + 0.008) / 1.008 * pi / 2); the cumulative product telescopes to
  // alpha_bar((i + 1) / T) / alpha_bar(0) until the last beta, which is capped at 0.999.
  const NoiseSchedule s(100);
  ASSERT_EQ(s.train_steps(), 100);
  EXPECT_NEAR(s.betas()[0], 6.312815983416931e-4, 1e-15);
  EXPECT_NEAR(s.alphas_cumprod()[0], 0.9993687184016583, 1e-15);
  EXPECT_NEAR(s.alphas_cumprod()[49], 0.49384359044063775, 1e-14);
  EXPECT_NEAR(s.alphas_cumprod()[98], 2.4285722793500596e-4, 1e-16);
  EXPECT_DOUBLE_EQ(s.betas()[99], 0.999);
  EXPECT_NEAR(s.alphas_cumprod()[99], 2.4285722793500615e-7, 1e-19);
  for (int i = 1; i < 100; ++i) EXPECT_LT(s.alphas_cumprod()[i], s.alphas_cumprod()[i - 1]);
}

TEST(NoiseSchedule, DdimTimestepsAreEvenlySpacedAndDescending) {
  const NoiseSchedule s(100);
  const std::vector<int> t16 = s.ddim_timesteps(16);  // step ratio 6, as diffusers' "leading"
  ASSERT_EQ(t16.size(), 16u);
  EXPECT_EQ(t16.front(), 90);
  EXPECT_EQ(t16.back(), 0);
  EXPECT_EQ(s.ddim_timesteps(10), (std::vector<int>{90, 80, 70, 60, 50, 40, 30, 20, 10, 0}));
  EXPECT_THROW(s.ddim_timesteps(101), Error);
}

TEST(NoiseSchedule, DdimWithTheTrueNoiseRecoversX0Exactly) {
  const NoiseSchedule s(100);
  const ag::Tensor x0 = random_var({3, 5, 10}, 1, -0.95, 0.95).data();
  const ag::Tensor eps = gaussian_noise({3, 5, 10}, 7, ag::DType::kF64);
  for (int steps : {10, 16, 20}) {
    const int t0 = s.ddim_timesteps(steps).front();
    const ag::Tensor x_T = s.add_noise(x0, eps, {t0, t0, t0});
    // An oracle denoiser: the noise that takes x0 to x_t at timestep t.
    const ag::Tensor out = s.ddim_sample(x_T, steps, [&](const ag::Tensor& x, int t) {
      const double a = s.alphas_cumprod()[static_cast<size_t>(t)];
      ag::Tensor e = ag::Tensor::empty(x.shape(), ag::DType::kF64);
      for (int64_t i = 0; i < x.numel(); ++i) e.data<double>()[i] = (x.at(i) - std::sqrt(a) * x0.at(i)) / std::sqrt(1 - a);
      return e;
    });
    for (int64_t i = 0; i < x0.numel(); ++i) ASSERT_NEAR(out.at(i), x0.at(i), 1e-12) << steps << " steps, element " << i;
  }
}

TEST(NoiseSchedule, DdimClipsTheX0EstimateToTheActionRange) {
  const NoiseSchedule s(100);
  const ag::Tensor x = ag::Tensor::full({1, 1, 1}, 3.0, ag::DType::kF64), zero = ag::Tensor::zeros({1, 1, 1}, ag::DType::kF64);
  // With zero predicted noise the x0 estimate is x / sqrt(abar) > 1; at the last step it is the output.
  EXPECT_DOUBLE_EQ(s.ddim_step(x, zero, 0, -1).at(0), 1.0);
}

TEST(GaussianNoise, IsReproducibleAndStandardNormal) {
  const ag::Tensor a = gaussian_noise({20000}, 42), b = gaussian_noise({20000}, 42), c = gaussian_noise({20000}, 43);
  EXPECT_EQ(a.to_vector(), b.to_vector());
  EXPECT_NE(a.to_vector(), c.to_vector());
  double mean = 0, sq = 0;
  for (double v : a.to_vector()) mean += v, sq += v * v;
  mean /= 20000;
  EXPECT_NEAR(mean, 0.0, 0.03);
  EXPECT_NEAR(sq / 20000 - mean * mean, 1.0, 0.04);
  const std::vector<int> t = uniform_timesteps(5000, 100, 9);
  EXPECT_EQ(t, uniform_timesteps(5000, 100, 9));
  EXPECT_EQ(*std::min_element(t.begin(), t.end()), 0);
  EXPECT_EQ(*std::max_element(t.begin(), t.end()), 99);
}

TEST(ConditionalUnet1D, JacobianOverInputConditionAndParameters) {
  nn::manual_seed(5);
  nn::DefaultDTypeGuard f64(ag::DType::kF64);
  UnetOptions o;
  o.input_dim = 2;
  o.global_cond_dim = 3;
  o.down_dims = {4, 8};
  o.kernel = 3;
  o.groups = 2;
  o.step_embed_dim = 4;
  ConditionalUnet1D unet(o);
  // Away from torch's zero-ish biases, so every path carries signal.
  for (Var* p : unet.parameters()) p->data().copy_from(random_var(p->shape(), static_cast<uint32_t>(p->numel()), -0.6, 0.6).data());
  const ag::Var x = random_var({2, 2, 5}, 11), cond = random_var({2, 3}, 12);  // odd horizon: trimmed upsampling
  std::vector<ag::Var> leaves{x, cond};
  for (Var* p : unet.parameters()) leaves.push_back(*p);
  const auto r = ag::check_jacobian(leaves, [&] { return unet.forward(x, {3, 71}, cond); });
  EXPECT_TRUE(r.ok) << r.report << " (max error " << r.max_abs_error << ")";
  EXPECT_GT(r.checked, 10000);
}

TEST(ConditionalUnet1D, KeepsOddHorizonsAndNamesLikePyTorch) {
  nn::manual_seed(6);
  UnetOptions o;
  o.input_dim = 10;
  o.global_cond_dim = 16;
  o.down_dims = {16, 32};
  o.step_embed_dim = 16;
  ConditionalUnet1D unet(o);
  for (int64_t L : {1, 5, 20}) {
    const ag::Var y = unet.forward(ag::Var(ag::Tensor::zeros({2, 10, L})), {0, 99}, ag::Var(ag::Tensor::zeros({2, 16})));
    EXPECT_EQ(y.shape(), (ag::Shape{2, 10, L}));
  }
  std::vector<std::string> names;
  for (const auto& [n, v] : unet.named_parameters()) names.push_back(n);
  for (const char* expected : {"diffusion_step_encoder.0.weight", "down_modules.0.0.blocks.0.block.0.weight", "down_modules.0.0.blocks.0.block.1.weight",
                               "down_modules.0.0.cond_encoder.linear.weight", "down_modules.0.0.residual_conv.weight", "down_modules.0.2.conv.weight",
                               "mid_modules.1.blocks.1.block.0.bias", "up_modules.0.0.residual_conv.weight", "up_modules.0.2.conv.weight",
                               "final_conv.0.block.0.weight", "final_conv.1.weight"})
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
}

}  // namespace
}  // namespace histpol::policy
