// The SE(3) augmentation's image warp: the plane homography moves a pixel exactly where the
// shifted scene point projects, the scaled intrinsics follow cv::resize's pixel centres, the
// warp of an image moves its content there, and on the simulator's own renders the warped image
// shows the objects where a render of the shifted scene shows them.
#include "libcore/dataset/image_warp.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "libcore/base/error.hpp"
#include "libcore/dataset/observation.hpp"
#include "libcore/sim/renderer.hpp"
#include "libcore/sim/task_util.hpp"
#include "libcore/sim/world.hpp"

using namespace histpol::dataset;

namespace {

// The simulator's global camera (sim scene.json): 640 x 480, 1.02 m in front of the base,
// 0.5 m up, looking down at the table at about 48 degrees.
ImageCamera sim_camera(int width, int height) {
  Eigen::Matrix3d K;
  K << 461.185, 0, 318.775, 0, 461.23, 244.19, 0, 0, 1;
  Eigen::Matrix4d T;
  T << 0.0, 0.6660157693088523, -0.7459376616259147, 1.02, 1.0, 0.0, 0.0, 0.0, 0.0, -0.7459376616259147,
      -0.6660157693088523, 0.5, 0, 0, 0, 1;
  return ImageCamera{intrinsics_for_resized_image(K, 640, 480, width, height), T};
}

Eigen::Vector2d project(const ImageCamera& c, const Eigen::Vector3d& p_base) {
  const Eigen::Vector3d p_cam = (c.T_base_cam.inverse() * p_base.homogeneous()).head<3>();
  return (c.K * p_cam).hnormalized();
}

Eigen::Vector2d apply(const Eigen::Matrix3d& H, const Eigen::Vector2d& uv) { return (H * uv.homogeneous()).hnormalized(); }

// Rotation about z by `yaw` about `center`, then an xy shift: the SE(3) augmentation's form.
Eigen::Matrix4d scene_shift(double yaw, const Eigen::Vector3d& center, double dx, double dy) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.topRightCorner<3, 1>() = center - T.topLeftCorner<3, 3>() * center + Eigen::Vector3d(dx, dy, 0);
  return T;
}

}  // namespace

TEST(ImageWarp, ScaledIntrinsicsKeepPixelCentres) {
  Eigen::Matrix3d K;
  K << 500, 0, 319.5, 0, 500, 239.5, 0, 0, 1;
  const Eigen::Matrix3d k = intrinsics_for_resized_image(K, 640, 480, 128, 96);
  // The full image's centre pixel (319.5, 239.5) is the small image's centre (63.5, 47.5).
  EXPECT_NEAR(k(0, 2), 63.5, 1e-12);
  EXPECT_NEAR(k(1, 2), 47.5, 1e-12);
  EXPECT_NEAR(k(0, 0), 100, 1e-12);
  EXPECT_NEAR(k(1, 1), 100, 1e-12);
  // Pixel 0's centre in the small image covers full pixels 0..4, whose centre is 2.
  const Eigen::Vector3d ray = K.inverse() * Eigen::Vector3d(2, 2, 1);
  EXPECT_NEAR((k * ray).hnormalized().x(), 0, 1e-12);
  EXPECT_THROW(intrinsics_for_resized_image(K, 0, 480, 128, 96), histpol::Error);
}

TEST(ImageWarp, HomographyMovesPlanePointsWhereTheShiftedPointsProject) {
  const ImageCamera cam = sim_camera(128, 96);
  const double plane_z = 0.02;
  const Eigen::Matrix4d T = scene_shift(0.35, Eigen::Vector3d(0.5, 0.0, 0.1), 0.03, -0.05);
  const Eigen::Matrix3d H = scene_shift_homography(cam, T, plane_z);
  for (const Eigen::Vector3d p : {Eigen::Vector3d(0.42, -0.16, plane_z), Eigen::Vector3d(0.66, 0.30, plane_z),
                                  Eigen::Vector3d(0.55, 0.05, plane_z)}) {
    const Eigen::Vector2d moved = project(cam, (T * p.homogeneous()).head<3>());
    EXPECT_LT((apply(H, project(cam, p)) - moved).norm(), 1e-9);
    // The shift is visible: several pixels at this size.
    EXPECT_GT((moved - project(cam, p)).norm(), 2.0);
  }
  // A point 5 cm above the plane moves only approximately (parallax). Under an xy shift (the
  // recipe's: no yaw) it still lands far closer than if the image stayed. A yaw turns the
  // 4.5 cm between the point and where its ray meets the plane, so it is the larger error.
  const Eigen::Vector3d high(0.55, 0.05, plane_z + 0.05);
  const Eigen::Matrix4d shift = scene_shift(0.0, Eigen::Vector3d::Zero(), 0.03, -0.05);
  const Eigen::Vector2d truth = project(cam, (shift * high.homogeneous()).head<3>());
  const double residual = (apply(scene_shift_homography(cam, shift, plane_z), project(cam, high)) - truth).norm();
  EXPECT_LT(residual, 0.25 * (truth - project(cam, high)).norm());
  EXPECT_LT((scene_shift_homography(cam, Eigen::Matrix4d::Identity(), plane_z) - Eigen::Matrix3d::Identity()).norm(), 1e-9);
}

TEST(ImageWarp, WarpedImageShowsTheSpotWhereTheShiftedPointProjects) {
  const ImageCamera cam = sim_camera(128, 96);
  const double plane_z = 0.0;
  const Eigen::Vector3d p(0.55, 0.02, plane_z);
  const Eigen::Matrix4d T = scene_shift(0.0, Eigen::Vector3d::Zero(), -0.04, 0.05);
  cv::Mat image(96, 128, CV_8UC3, cv::Scalar(20, 20, 20));
  const Eigen::Vector2d at = project(cam, p);
  cv::circle(image, cv::Point(cvRound(at.x()), cvRound(at.y())), 2, cv::Scalar(255, 255, 255), cv::FILLED);
  const cv::Mat warped = warp_image_with_scene_shift(image, cam, T, plane_z);
  ASSERT_EQ(warped.size(), image.size());
  // The spot's brightness-weighted centre, before and after: it moves as the projection does.
  auto centre = [](const cv::Mat& img) {
    cv::Mat gray;
    cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
    gray = gray - 20;
    const cv::Moments m = cv::moments(gray);
    return Eigen::Vector2d(m.m10 / m.m00, m.m01 / m.m00);
  };
  const Eigen::Vector2d expected = project(cam, (T * p.homogeneous()).head<3>());
  EXPECT_LT((centre(warped) - centre(image) - (expected - at)).norm(), 0.5);
  EXPECT_GT((expected - at).norm(), 3.0);
  EXPECT_EQ(cv::norm(warp_image_with_scene_shift(image, cam, Eigen::Matrix4d::Identity(), plane_z), image, cv::NORM_INF), 0);
}

namespace {

// The cached-size mask of object `id` (1-based) in a 640 x 480 render: the share of each
// small pixel it covers, resized as the dataset resizes colour.
cv::Mat small_mask(const histpol::sim::World& world, const histpol::sim::CameraModel& cam, uint8_t id) {
  std::vector<histpol::sim::RenderItem> items, objects;
  world.render_items(items);
  for (const auto& item : items)
    if (item.id >= 1 && item.id < histpol::sim::kHandId) objects.push_back(item);
  histpol::sim::Renderer renderer;
  histpol::sim::RenderBuffers out;
  renderer.render(cam, objects, out);
  cv::Mat mask, small;
  cv::Mat(out.ids == id).convertTo(mask, CV_32F, 1.0 / 255);
  cv::resize(mask, small, {128, 96}, 0, 0, cv::INTER_AREA);
  return small;
}

Eigen::Vector2d centroid(const cv::Mat& mask) {
  const cv::Moments m = cv::moments(mask);
  return Eigen::Vector2d(m.m10 / m.m00, m.m01 / m.m00);
}

}  // namespace

TEST(ImageWarp, WarpedRenderMatchesARenderOfTheShiftedScene) {
  namespace sim = histpol::sim;
  sim::World world;
  const int coaster = world.add_object(sim::detail::coaster_spec("coaster", sim::detail::palette(0), 1),
                                       sim::make_pose(sim::Vec3(0.58, 0.12, 0)));
  const int toy = world.add_object(sim::detail::toy_spec("toy", 0, sim::detail::palette(3), 2),
                                   sim::make_pose(sim::Vec3(0.48, -0.10, 0)));
  const sim::CameraModel cam = sim::default_global_camera(640, 480);
  const ImageCamera cached{intrinsics_for_resized_image(cam.K(), 640, 480, 128, 96), cam.T_base_cam.matrix()};
  const double plane_z = 0.01;  // the objects' mean height, as the dataset takes it
  const Eigen::Matrix4d T = scene_shift(0.0, Eigen::Vector3d::Zero(), 0.03, -0.03);  // the recipe's 3 cm
  const cv::Mat before_coaster = small_mask(world, cam, static_cast<uint8_t>(coaster + 1));
  const cv::Mat before_toy = small_mask(world, cam, static_cast<uint8_t>(toy + 1));
  for (const int i : {coaster, toy}) world.object(i).T_parent_obj.translation() += T.topRightCorner<3, 1>();
  for (const auto& [id, before] : {std::pair{coaster, before_coaster}, std::pair{toy, before_toy}}) {
    const cv::Mat truth = small_mask(world, cam, static_cast<uint8_t>(id + 1));
    const cv::Mat warped = warp_image_with_scene_shift(before, cached, T, plane_z);
    const double moved = (centroid(truth) - centroid(before)).norm();
    const double residual = (centroid(truth) - centroid(warped)).norm();
    EXPECT_GT(moved, 2.0) << "3 cm is a few pixels at 128 x 96";
    // The coaster (8 mm high) lies on the plane; the 5 cm toy reaches 4 cm above it.
    EXPECT_LT(residual, id == coaster ? 0.15 : 0.25) << "object " << id << " moved " << moved << " px";
    EXPECT_GT(cv::sum(cv::min(truth, warped))[0] / cv::sum(cv::max(truth, warped))[0], 0.8) << "overlap (soft IoU)";
  }
}
