// The depth side of the 3D tracker on the analytic scene: pose scores and point-to-plane ICP.
#include "libcore/perception/depth_fit.hpp"

#include <gtest/gtest.h>

#include "libcore/base/pose.hpp"
#include "tests/libcore/perception/synthetic_scene.hpp"

using namespace histpol;
using namespace histpol::perception;

namespace {

Eigen::Matrix4d lifted(double dz) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T(2, 3) = dz;
  return T;
}

}  // namespace

TEST(DepthFit, ScoreSeesThroughADepartedPoseAndSupportsTheTrueOne) {
  const test::SyntheticScene scene;
  const auto cam = scene.camera();
  cv::Mat color, depth, mask;
  scene.render(0, color, depth, &mask);
  const Eigen::Matrix4d T_bc = scene.T_base_cam();
  const DepthView view0{depth, 1000.0, cam, T_bc, rigid_inverse(T_bc)};
  const SurfaceModel model = build_surface_model(mask, view0, 100);
  ASSERT_GE(model.points.size(), 60u);
  const int f = 10;
  scene.render(f, color, depth);
  const DepthView view{depth, 1000.0, cam, T_bc, rigid_inverse(T_bc)};
  const Eigen::Matrix4d truth = scene.plate_pose(f) * rigid_inverse(scene.plate_pose(0));
  const DepthScore at_truth = score_pose(model, truth, view, 0.01);
  EXPECT_GE(at_truth.support, 0.95 * at_truth.in_view);
  EXPECT_EQ(at_truth.through, 0);
  // Floating 3 cm above its true place, the camera sees the plate below the predicted surface.
  const DepthScore floating = score_pose(model, lifted(0.03) * truth, view, 0.01);
  EXPECT_GE(floating.through, 0.8 * floating.in_view);
}

TEST(DepthFit, PointToPlaneIcpRemovesAnOffsetAlongTheNormal) {
  const test::SyntheticScene scene;
  const auto cam = scene.camera();
  cv::Mat color, depth, mask;
  scene.render(0, color, depth, &mask);
  const Eigen::Matrix4d T_bc = scene.T_base_cam();
  const DepthView view0{depth, 1000.0, cam, T_bc, rigid_inverse(T_bc)};
  const SurfaceModel model = build_surface_model(mask, view0, 100);
  const int f = 10;
  scene.render(f, color, depth);
  const DepthView view{depth, 1000.0, cam, T_bc, rigid_inverse(T_bc)};
  const Eigen::Matrix4d truth = scene.plate_pose(f) * rigid_inverse(scene.plate_pose(0));
  // 1.5 cm too high and tilted by 3 degrees about the plate's centre.
  const Eigen::Vector3d c = truth.topLeftCorner<3, 3>() * model.centroid + truth.topRightCorner<3, 1>();
  Eigen::Matrix4d tilt = Eigen::Matrix4d::Identity();
  tilt.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX()).toRotationMatrix();
  tilt.topRightCorner<3, 1>() = c - tilt.topLeftCorner<3, 3>() * c;
  const Eigen::Matrix4d start = lifted(0.015) * tilt * truth;
  const DepthAlignSummary fit = align_to_depth(model, start, view, {}, {});
  EXPECT_GE(fit.associations, 50);
  // A plane fixes the offset along its normal and its tilt; each surface point lands on it.
  for (const Eigen::Vector3d& m : model.points) {
    const double z_fit = (fit.T.topLeftCorner<3, 3>() * m + fit.T.topRightCorner<3, 1>()).z();
    const double z_true = (truth.topLeftCorner<3, 3>() * m + truth.topRightCorner<3, 1>()).z();
    ASSERT_NEAR(z_fit, z_true, 0.002);
  }
}
