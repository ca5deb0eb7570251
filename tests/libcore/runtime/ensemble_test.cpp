// Temporal ensembling: the weights of each mode, the identity on constant chunks, 6D averaging.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "libcore/dataset/rotation6d.hpp"
#include "libcore/runtime/ensemble.hpp"

namespace histpol::runtime {
namespace {

Action10 action(const Eigen::Vector3d& p, const Eigen::Matrix3d& R, double width) {
  Action10 a;
  a.head<3>() = p;
  a.segment<6>(3) = dataset::rotation_to_6d(R);
  a[9] = width;
  return a;
}

TEST(Ensemble, WeightsFollowEachMode) {
  const std::vector<int64_t> ages = {8, 4, 0};  // oldest chunk first
  EnsembleOptions o;
  o.mode = EnsembleMode::kAct;
  std::vector<double> w = ensemble_weights(o, ages);
  const double s = std::exp(-0.08) + std::exp(-0.04) + 1;
  EXPECT_NEAR(w[0], std::exp(-0.08) / s, 1e-15);
  EXPECT_NEAR(w[1], std::exp(-0.04) / s, 1e-15);
  EXPECT_NEAR(w[2], 1 / s, 1e-15);
  EXPECT_LT(w[0], w[2]);  // RISE's act: w = exp(-k * age), the newest weighs slightly more
  o.mode = EnsembleMode::kHato;
  w = ensemble_weights(o, ages);
  const double h = std::pow(0.5, 8) + std::pow(0.5, 4) + 1;
  EXPECT_NEAR(w[0], std::pow(0.5, 8) / h, 1e-15);
  EXPECT_NEAR(w[2], 1 / h, 1e-15);
  o.mode = EnsembleMode::kAvg;
  for (double x : ensemble_weights(o, ages)) EXPECT_DOUBLE_EQ(x, 1.0 / 3);
  o.mode = EnsembleMode::kNew;
  EXPECT_EQ(ensemble_weights(o, ages), (std::vector<double>{0, 0, 1}));
  o.mode = EnsembleMode::kOld;
  EXPECT_EQ(ensemble_weights(o, ages), (std::vector<double>{1, 0, 0}));
  for (const char* m : {"new", "old", "avg", "act", "hato"}) EXPECT_STREQ(ensemble_mode_name(parse_ensemble_mode(m)), m);
}

TEST(Ensemble, ConstantChunksGiveTheConstantBackAtEveryStep) {
  const Action10 a = action({0.4, -0.1, 0.2}, Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix(), 0.05);
  for (EnsembleMode mode : {EnsembleMode::kNew, EnsembleMode::kOld, EnsembleMode::kAvg, EnsembleMode::kAct, EnsembleMode::kHato}) {
    TemporalEnsemble e({mode});
    for (int64_t step = 0; step < 60; ++step) {
      if (step % 4 == 0) e.add(step, std::vector<Action10>(20, a));
      const auto out = e.at(step);
      ASSERT_TRUE(out);
      EXPECT_LT((*out - a).cwiseAbs().maxCoeff(), 1e-12) << ensemble_mode_name(mode) << " step " << step;
      EXPECT_EQ(e.contributors(), std::min<int>(5, static_cast<int>(step / 4) + 1));  // 20 / 4 chunks overlap
    }
  }
}

TEST(Ensemble, ActCombinesTheDueActionsOfOverlappingChunks) {
  TemporalEnsemble e;  // act, k = 0.01
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  std::vector<Action10> c0, c4;
  for (int h = 0; h < 8; ++h) c0.push_back(action({0.1 * h, 0, 0}, I, 0.01 * h));
  for (int h = 0; h < 8; ++h) c4.push_back(action({1.0 + h, 0, 0}, I, 0.08));
  e.add(0, c0);
  EXPECT_NEAR((*e.at(0))[0], 0.0, 1e-15);
  e.add(4, c4);
  // Step 5: chunk 0's action 5 (age 5) and chunk 4's action 1 (age 1).
  const double w0 = std::exp(-0.05), w1 = std::exp(-0.01);
  const auto out = e.at(5);
  ASSERT_TRUE(out);
  EXPECT_NEAR((*out)[0], (w0 * 0.5 + w1 * 2.0) / (w0 + w1), 1e-12);
  EXPECT_NEAR((*out)[9], (w0 * 0.05 + w1 * 0.08) / (w0 + w1), 1e-12);
  EXPECT_EQ(e.contributors(), 2);
  EXPECT_TRUE(e.at(11));   // chunk 4 still covers step 11
  EXPECT_FALSE(e.at(12));  // nothing covers step 12
}

TEST(Ensemble, RotationIsAveragedIn6DThenReorthonormalised) {
  const Eigen::Matrix3d Ra = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Matrix3d Rb = Eigen::AngleAxisd(-0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Action10 mean = combine_actions({action({0, 0, 0}, Ra, 0), action({0, 0, 0}, Rb, 0)}, {0.5, 0.5});
  const Eigen::Matrix3d R = dataset::rotation_from_6d(mean.segment<6>(3));
  EXPECT_LT((R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  // The stored 6D is itself orthonormal (a plain 6D mean of these rows would have norm cos 0.4).
  EXPECT_NEAR(mean.segment<3>(3).norm(), 1.0, 1e-12);
  EXPECT_NEAR(mean.segment<3>(6).norm(), 1.0, 1e-12);
  EXPECT_NEAR(mean.segment<3>(3).dot(mean.segment<3>(6)), 0.0, 1e-12);
}

TEST(Ensemble, ChunksMustArriveInOrder) {
  TemporalEnsemble e;
  e.add(4, std::vector<Action10>(4, Action10::Zero()));
  EXPECT_THROW(e.add(4, std::vector<Action10>(4, Action10::Zero())), std::exception);
}

}  // namespace
}  // namespace histpol::runtime
