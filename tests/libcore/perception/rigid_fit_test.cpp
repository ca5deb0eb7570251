// Robust rigid fitting recovers a known motion despite outliers; Kabsch is exact on clean data.
#include "libcore/perception/rigid_fit.hpp"

#include <gtest/gtest.h>

#include <random>

#include "libcore/base/pose.hpp"
#include "libcore/geometry/camera.hpp"

using namespace histpol;
using namespace histpol::perception;

TEST(RigidFit, RecoversMotionDespiteOutliers) {
  Pose7 p;
  p << 0.1, -0.05, 0.02, 0.9659, 0, 0.2588, 0;  // 30 degrees about y
  const Eigen::Matrix4d T = pose7_to_matrix(p);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 0.001);
  std::vector<Eigen::Vector3d> model, observed;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3d m(0.1 * std::sin(i), 0.1 * std::cos(3 * i), 0.05 * std::sin(7 * i));
    model.push_back(m);
    Eigen::Vector3d o = geometry::transform_point(T, m) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    if (i % 5 == 0) o += Eigen::Vector3d(0.2, 0.1, -0.3);  // 20 % gross outliers (an occluder)
    observed.push_back(o);
  }
  const RigidFitSummary s = fit_rigid(model, observed, Eigen::Matrix4d::Identity());
  EXPECT_LT((s.T.topRightCorner<3, 1>() - T.topRightCorner<3, 1>()).norm(), 0.003);
  EXPECT_LT((s.T.topLeftCorner<3, 3>() - T.topLeftCorner<3, 3>()).norm(), 0.02);
}

TEST(RigidFit, KabschIsExactOnCleanData) {
  Pose7 p;
  p << -0.3, 0.2, 0.1, 0.5, 0.5, 0.5, 0.5;
  const Eigen::Matrix4d T = pose7_to_matrix(p);
  std::vector<Eigen::Vector3d> model = {{0, 0, 0}, {0.1, 0, 0}, {0, 0.1, 0}, {0, 0, 0.1}};
  std::vector<Eigen::Vector3d> observed;
  for (const auto& m : model) observed.push_back(geometry::transform_point(T, m));
  EXPECT_LT((kabsch(model, observed) - T).norm(), 1e-12);
}
