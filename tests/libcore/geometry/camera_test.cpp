// Back-projection on the real TUM RGB-D Kinect frame (fx = fy = 525, cx = 319.5, cy = 239.5,
// depth factor 5000): lifting then projecting returns every pixel exactly, depth is preserved,
// and the scene's geometry is plausible.
#include "libcore/geometry/camera.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "libcore/base/pose.hpp"

using namespace histpol;
using namespace histpol::geometry;

namespace {
const std::filesystem::path kShared = HISTPOL_SHARED_DIR "/data";
}

TEST(Camera, LiftsAndProjectsTheRealTumFrameExactly) {
  if (!std::filesystem::exists(kShared / "TUM_depth.png"))
    GTEST_SKIP() << "../shared/data/TUM_depth.png is absent; skipping the real-frame back-projection test";
  const cv::Mat depth = cv::imread((kShared / "TUM_depth.png").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat color = cv::imread((kShared / "TUM_color.png").string(), cv::IMREAD_COLOR);
  ASSERT_EQ(depth.type(), CV_16UC1);
  ASSERT_EQ(depth.size(), cv::Size(640, 480));
  ASSERT_EQ(color.size(), depth.size());
  Eigen::Matrix3d K;
  K << 525, 0, 319.5, 0, 525, 239.5, 0, 0, 1;
  const PinholeCamera cam = PinholeCamera::from_K(K, 640, 480);
  const auto points = depth_to_points(depth, cam, 5000.0);
  EXPECT_EQ(static_cast<int>(points.size()), cv::countNonZero(depth));
  std::vector<double> z;
  double worst_pixel = 0, worst_depth = 0;
  for (const auto& p : points) {
    const Eigen::Vector2d uv = cam.project(p.X_cam);
    worst_pixel = std::max(worst_pixel, (uv - Eigen::Vector2d(p.u, p.v)).norm());
    worst_depth = std::max(worst_depth, std::abs(p.X_cam.z() - depth.at<uint16_t>(p.v, p.u) / 5000.0));
    z.push_back(p.X_cam.z());
  }
  EXPECT_LT(worst_pixel, 1e-9);
  EXPECT_EQ(worst_depth, 0.0);
  std::nth_element(z.begin(), z.begin() + static_cast<long>(z.size() / 2), z.end());
  EXPECT_NEAR(z[z.size() / 2], 2.4, 0.4) << "the TUM office scene's median depth is about 2.4 m";
  // A known pixel: the principal point lifts onto the optical axis.
  const Eigen::Vector3d axis = cam.backproject(319.5, 239.5, 2.0);
  EXPECT_DOUBLE_EQ(axis.x(), 0.0);
  EXPECT_DOUBLE_EQ(axis.y(), 0.0);
}

TEST(Camera, TransformsIntoTheBaseFrame) {
  Pose7 p;
  p << 1, 2, 3, 0.7071067811865476, 0, 0, 0.7071067811865476;  // 90 degrees about z
  const Eigen::Vector3d X = transform_point(pose7_to_matrix(p), {1, 0, 0});
  EXPECT_NEAR(X.x(), 1, 1e-12);
  EXPECT_NEAR(X.y(), 3, 1e-12);
  EXPECT_NEAR(X.z(), 3, 1e-12);
  EXPECT_LT((rigid_inverse(pose7_to_matrix(p)) * pose7_to_matrix(p) - Eigen::Matrix4d::Identity()).norm(), 1e-12);
}
