// Optimiser steps against values computed by hand from torch's update rules.
#include <gtest/gtest.h>

#include <cmath>

#include "libcore/autograd/parallel.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/nn/layers.hpp"
#include "libcore/optim/optim.hpp"

namespace histpol::optim {
namespace {

using nn::Var;

// A module with two scalar-ish parameters "w" (decayed) and "b" (excluded from decay).
struct TwoParams : nn::Module {
  TwoParams(double w0, double b0) {
    register_parameter("w", w, Tensor::full({1}, w0, ag::DType::kF64));
    register_parameter("b", b, Tensor::full({1}, b0, ag::DType::kF64));
  }
  Var w, b;
};

void set_grads(nn::FlatParameters& flat, double gw, double gb) {
  flat.grads().data<double>()[0] = gw;
  flat.grads().data<double>()[1] = gb;
}

TEST(AdamW, TwoStepsMatchHandComputedValues) {
  TwoParams m(1.0, 1.0);
  nn::FlatParameters flat(m);
  AdamW opt(flat, {0.1, 0.9, 0.999, 1e-8, 0.01});
  opt.set_weight_decay_filter([](const std::string& name) { return name == "w"; });
  // Step 1, g = 0.5: decay w by lr*wd, then m_hat = g, v_hat = g^2, so each moves by lr.
  set_grads(flat, 0.5, 0.5);
  opt.step();
  const double delta1 = 0.1 * 0.5 / (0.5 + 1e-8);
  EXPECT_NEAR(m.w.data().at(0), 1.0 * (1 - 0.001) - delta1, 1e-12);
  EXPECT_NEAR(m.b.data().at(0), 1.0 - delta1, 1e-12);
  // Step 2, g = -1: m = 0.9*0.05 - 0.1 = -0.055, v = 0.999*0.00025 + 0.001 = 0.00124975.
  set_grads(flat, -1.0, -1.0);
  opt.step();
  const double m_hat = -0.055 / (1 - 0.81), v_hat = 0.00124975 / (1 - 0.998001);
  const double delta = 0.1 * m_hat / (std::sqrt(v_hat) + 1e-8);
  EXPECT_NEAR(m.w.data().at(0), (0.999 - delta1) * (1 - 0.001) - delta, 1e-12);
  EXPECT_NEAR(m.b.data().at(0), 1.0 - delta1 - delta, 1e-12);
  EXPECT_EQ(opt.steps(), 2);
}

TEST(SGD, MomentumAndNesterovMatchTorchRule) {
  TwoParams m(1.0, 2.0);
  nn::FlatParameters flat(m);
  SGD opt(flat, {0.1, 0.9, 0.0, false});
  set_grads(flat, 1.0, 1.0);
  opt.step();  // buf = g = 1
  EXPECT_NEAR(m.w.data().at(0), 0.9, 1e-12);
  set_grads(flat, 1.0, 1.0);
  opt.step();  // buf = 0.9 + 1 = 1.9
  EXPECT_NEAR(m.w.data().at(0), 0.9 - 0.19, 1e-12);

  TwoParams n(1.0, 1.0);
  nn::FlatParameters flat_n(n);
  SGD nesterov(flat_n, {0.1, 0.5, 0.1, true});
  set_grads(flat_n, 1.0, 1.0);
  nesterov.step();  // d = 1 + 0.1*1 = 1.1; buf = 1.1; d = 1.1 + 0.5*1.1 = 1.65
  EXPECT_NEAR(n.w.data().at(0), 1.0 - 0.165, 1e-12);
}

TEST(Schedule, CosineWithWarmup) {
  EXPECT_DOUBLE_EQ(cosine_with_warmup(0, 1.0, 10, 110), 0.0);
  EXPECT_DOUBLE_EQ(cosine_with_warmup(5, 1.0, 10, 110), 0.5);
  EXPECT_DOUBLE_EQ(cosine_with_warmup(10, 1.0, 10, 110), 1.0);
  EXPECT_NEAR(cosine_with_warmup(60, 1.0, 10, 110), 0.5, 1e-12);
  EXPECT_NEAR(cosine_with_warmup(60, 1.0, 10, 110, 0.2), 0.6, 1e-12);
  EXPECT_DOUBLE_EQ(cosine_with_warmup(500, 1.0, 10, 110, 0.2), 0.2);
}

TEST(Clipping, ScalesToMaxNormOnlyWhenAbove) {
  Tensor g = Tensor::from_values({2}, {3.0, 4.0}, ag::DType::kF64);
  EXPECT_DOUBLE_EQ(clip_grad_norm(g, 10.0), 5.0);
  EXPECT_DOUBLE_EQ(g.at(0), 3.0);
  EXPECT_DOUBLE_EQ(clip_grad_norm(g, 1.0), 5.0);
  EXPECT_NEAR(g.at(0), 3.0 / (5.0 + 1e-6), 1e-12);
  EXPECT_NEAR(global_norm(g), 1.0, 1e-6);
}

TEST(Clipping, GlobalNormIsIndependentOfThreadCount) {
  Tensor big = Tensor::empty({100003});
  for (int64_t i = 0; i < big.numel(); ++i) big.data<float>()[i] = std::sin(0.37f * i);
  ag::set_num_threads(1);
  const double one = global_norm(big);
  ag::set_num_threads(2);
  EXPECT_EQ(global_norm(big), one);
}

TEST(EMA, FixedDecayAndWarmup) {
  TwoParams m(0.0, 0.0);
  nn::FlatParameters flat(m);
  EMA ema(flat, {0.9});
  flat.values().fill(1.0);
  ema.update();
  EXPECT_NEAR(ema.shadow().at(0), 0.1, 1e-12);
  ema.update();
  EXPECT_NEAR(ema.shadow().at(0), 0.19, 1e-12);
  ema.copy_to(flat);
  EXPECT_NEAR(m.w.data().at(0), 0.19, 1e-12);

  EMA warm(flat, {0.9999, true, 0.75});
  EXPECT_DOUBLE_EQ(warm.current_decay(), 0.0);  // 1 - 1^-0.75: the first update copies
  warm.update();
  EXPECT_NEAR(warm.current_decay(), 1 - std::pow(2.0, -0.75), 1e-12);
}

}  // namespace
}  // namespace histpol::optim
