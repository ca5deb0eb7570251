// The hand-carry and identity pieces of the 3D tracker on the analytic scene: the occluder's
// motion from the pixels covering an object, surfaces in contact, and look-alike objects.
#include "libcore/perception/occluder_motion.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "libcore/base/pose.hpp"
#include "libcore/perception/redetection.hpp"
#include "tests/libcore/perception/synthetic_scene.hpp"

using namespace histpol;
using namespace histpol::perception;

namespace {

struct Frames {
  test::SyntheticScene scene;
  geometry::PinholeCamera cam = scene.camera();
  Eigen::Matrix4d T_bc = scene.T_base_cam();
  cv::Mat color0, depth0, mask0;
  SurfaceModel plate;
  Frames() {
    scene.render(0, color0, depth0, &mask0);
    plate = build_surface_model(mask0, view(depth0), 100);
  }
  DepthView view(const cv::Mat& depth) const { return {depth, 1000.0, cam, T_bc, rigid_inverse(T_bc)}; }
  Eigen::Matrix4d plate_motion(int f) const { return scene.plate_pose(f) * rigid_inverse(scene.plate_pose(0)); }
};

Eigen::Matrix4d shifted(const Eigen::Vector3d& t) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topRightCorner<3, 1>() = t;
  return T;
}

}  // namespace

TEST(OccluderMotion, PixelsCoveringThePlateMoveWithTheBar) {
  const Frames s;
  cv::Mat color, depth;
  const int f = (s.scene.occlusion_begin + s.scene.occlusion_end) / 2;
  s.scene.render(f, color, depth);
  const OccluderSample covered = occluder_pixels(s.plate, s.plate_motion(f), s.view(depth));
  ASSERT_GE(covered.px.size(), 8u);
  // Every sampled pixel shows the bar, 12 cm above the table, not the 3 cm high plate.
  for (const Eigen::Vector3d& X : covered.X_base) EXPECT_NEAR(X.z(), 0.12, 0.01);
  // Uncovered, nothing occludes it.
  s.scene.render(0, color, depth);
  EXPECT_TRUE(occluder_pixels(s.plate, s.plate_motion(0), s.view(depth)).px.empty());

  // The bar's pixels, found again 3 cm further along y in the next frame, give its translation.
  const Eigen::Vector3d move(0, 0.03, 0);
  const Eigen::Matrix4d T_cb = rigid_inverse(s.T_bc);
  std::vector<cv::Point2f> to;
  std::vector<double> z;
  for (const Eigen::Vector3d& X : covered.X_base) {
    const Eigen::Vector3d Xc = T_cb.topLeftCorner<3, 3>() * (X + move) + T_cb.topRightCorner<3, 1>();
    const Eigen::Vector2d uv = s.cam.project(Xc);
    to.emplace_back(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
    z.push_back(Xc.z());
  }
  // The next depth frame: the occluder's depth around each pixel where it was found.
  auto depth_at_found = [&] {
    cv::Mat next(depth.size(), CV_16U, cv::Scalar(0));
    for (size_t i = 0; i < to.size(); ++i)
      cv::rectangle(next, cv::Rect(static_cast<int>(to[i].x + 0.5f) - 1, static_cast<int>(to[i].y + 0.5f) - 1, 3, 3),
                    cv::Scalar(std::round(z[i] * 1000)), cv::FILLED);
    return next;
  };
  std::vector<uint8_t> ok(to.size(), 1);
  const cv::Mat next = depth_at_found();
  const auto t = occluder_translation(covered, to, ok, s.view(next));
  ASSERT_TRUE(t.has_value());
  EXPECT_LT((*t - move).norm(), 0.004);
  // Lucas-Kanade lost most of them: too few agree to tell the motion.
  std::fill(ok.begin() + 2, ok.end(), uint8_t{0});
  EXPECT_FALSE(occluder_translation(covered, to, ok, s.view(next)).has_value());
  // Half go one way, half another (two occluders): no consensus, no estimate.
  std::fill(ok.begin(), ok.end(), uint8_t{1});
  for (size_t i = 0; i < to.size(); i += 2) to[i].x += 25;
  EXPECT_FALSE(occluder_translation(covered, to, ok, s.view(depth_at_found())).has_value());
}

TEST(OccluderMotion, SurfacesTouchOnlyWhenClose) {
  const Frames s;
  const Eigen::Matrix4d I = Eigen::Matrix4d::Identity();
  // A copy of the plate's surface beside it along y, 1 cm apart, touches; 5 cm apart it does not.
  double y_min = 1e9, y_max = -1e9;
  for (const Eigen::Vector3d& p : s.plate.points) y_min = std::min(y_min, p.y()), y_max = std::max(y_max, p.y());
  const double width = y_max - y_min;
  EXPECT_TRUE(in_contact(s.plate, I, s.plate, shifted({0, width + 0.01, 0}), 0.02));
  EXPECT_FALSE(in_contact(s.plate, I, s.plate, shifted({0, width + 0.05, 0}), 0.02));
  EXPECT_FALSE(in_contact(s.plate, I, SurfaceModel{}, I, 0.02));
}

TEST(Redetection, IdenticalTexturesLookAlikeDifferentOnesDoNot) {
  const Frames s;
  cv::Mat gray;
  cv::cvtColor(s.color0, gray, cv::COLOR_BGR2GRAY);
  Redetector redetector;
  const ObjectAppearance plate = redetector.describe(gray, s.mask0, s.view(s.depth0));
  ASSERT_GE(plate.descriptors.rows, 8);
  // The same texture seen again (a twin) looks alike; the table around it does not.
  EXPECT_TRUE(look_alike(plate, plate));
  cv::Mat table = cv::Mat::zeros(s.mask0.size(), CV_8U);
  cv::rectangle(table, cv::Rect(0, s.mask0.rows / 2, s.mask0.cols, s.mask0.rows / 2), 255, cv::FILLED);
  cv::Mat dilated;
  cv::dilate(s.mask0, dilated, cv::getStructuringElement(cv::MORPH_RECT, {25, 25}));
  table.setTo(0, dilated);
  const ObjectAppearance other = redetector.describe(gray, table, s.view(s.depth0));
  ASSERT_GE(other.descriptors.rows, 8);
  EXPECT_FALSE(look_alike(plate, other));
}
