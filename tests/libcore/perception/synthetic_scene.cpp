// Ray casting against three rectangles (table, plate, bar) with procedural textures.
#include "tests/libcore/perception/synthetic_scene.hpp"

#include <cmath>

#include "libcore/base/pose.hpp"

namespace histpol::test {
namespace {

constexpr double kPlateHalf = 0.06, kPlateHeight = 0.03, kBarHeight = 0.12;

// Feature-rich texture: bilinearly interpolated value noise on a 12 mm lattice (about 5 px: no aliasing) (corner-like
// structure everywhere, no periodic stripes), distinct per surface.
double lattice(int i, int j, int surface) {
  uint32_t h = static_cast<uint32_t>(i) * 73856093u ^ static_cast<uint32_t>(j) * 19349663u ^ static_cast<uint32_t>(surface) * 83492791u;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return (h & 0xffff) / 65535.0;
}

cv::Vec3b texture(double x, double y, int surface) {
  const double gx = x / 0.012, gy = y / 0.012;
  const int i = static_cast<int>(std::floor(gx)), j = static_cast<int>(std::floor(gy));
  const double fx = gx - i, fy = gy - j;
  const double v = (1 - fx) * (1 - fy) * lattice(i, j, surface) + fx * (1 - fy) * lattice(i + 1, j, surface) +
                   (1 - fx) * fy * lattice(i, j + 1, surface) + fx * fy * lattice(i + 1, j + 1, surface);
  const uint8_t g = static_cast<uint8_t>(30 + 210 * v);
  if (surface == 0) return {static_cast<uint8_t>(g / 2), static_cast<uint8_t>(g * 0.7), g};
  if (surface == 1) return {g, static_cast<uint8_t>(255 - g), static_cast<uint8_t>(g / 3)};
  return {static_cast<uint8_t>(g / 3), g, static_cast<uint8_t>(g / 2)};
}

Eigen::Matrix4d bar_pose(int frame, int begin, int end) {
  // The bar sweeps along y across the plate between `begin` and `end`, elsewhere far away.
  const double s = (frame - (begin - 3)) / static_cast<double>(end - begin + 6);
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topRightCorner<3, 1>() = Eigen::Vector3d(0.62, -0.45 + 0.9 * std::clamp(s, 0.0, 1.0), kBarHeight);
  return T;
}

}  // namespace

geometry::PinholeCamera SyntheticScene::camera() const {
  return {300.0 * width / 320, 300.0 * width / 320, width / 2.0 - 0.5, height / 2.0 - 0.5, width, height};
}

Eigen::Matrix4d SyntheticScene::T_base_cam() const {
  // Camera at (1.05, 0, 0.55) looking at (0.6, 0, 0); OpenCV axes: x right, y down, z forward.
  const Eigen::Vector3d eye(1.05, 0, 0.55), target(0.6, 0, 0);
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d(0, 0, 1)).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.block<3, 1>(0, 0) = x;
  T.block<3, 1>(0, 1) = y;
  T.block<3, 1>(0, 2) = z;
  T.topRightCorner<3, 1>() = eye;
  return T;
}

Eigen::Matrix4d SyntheticScene::plate_pose(int frame) const {
  const double s = frame / static_cast<double>(frames - 1);
  Pose7 p;
  const double zig = shake_m * std::sin(1.9 * frame);  // reverses almost every frame
  const double yaw = 0.5 * s + 4 * zig;
  p << 0.6 + 0.05 * s + zig, -0.08 + 0.16 * s, kPlateHeight, std::cos(yaw / 2), 0, 0, std::sin(yaw / 2);
  return pose7_to_matrix(p);
}

void SyntheticScene::render(int frame, cv::Mat& color, cv::Mat& depth, cv::Mat* plate_mask) const {
  const geometry::PinholeCamera cam = camera();
  const Eigen::Matrix4d T_bc = T_base_cam();
  const Eigen::Matrix4d plate_inv = rigid_inverse(plate_pose(frame));
  const Eigen::Matrix4d bar = bar_pose(frame, occlusion_begin, occlusion_end), bar_inv = rigid_inverse(bar);
  color.create(height, width, CV_8UC3);
  depth.create(height, width, CV_16UC1);
  if (plate_mask) *plate_mask = cv::Mat::zeros(height, width, CV_8U);
  const Eigen::Vector3d origin = T_bc.topRightCorner<3, 1>();
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u) {
      const Eigen::Vector3d dir = T_bc.topLeftCorner<3, 3>() * cam.backproject(u, v, 1.0);  // z_cam = 1 per unit
      double best = 1e9;
      int surface = -1;
      Eigen::Vector3d hit_local;
      auto try_plane = [&](double height_m, const Eigen::Matrix4d& inv, double hx, double hy, int id) {
        const double t = (height_m - origin.z()) / dir.z();
        if (t <= 0 || t >= best) return;
        const Eigen::Vector3d X = origin + t * dir;
        const Eigen::Vector3d L = inv.topLeftCorner<3, 3>() * X + inv.topRightCorner<3, 1>();
        if (std::abs(L.x()) > hx || std::abs(L.y()) > hy) return;
        best = t, surface = id, hit_local = L;
      };
      try_plane(0.0, Eigen::Matrix4d::Identity(), 10, 10, 0);
      try_plane(kPlateHeight, plate_inv, kPlateHalf, kPlateHalf, 1);
      try_plane(kBarHeight, bar_inv, 0.09, 0.035, 2);
      color.at<cv::Vec3b>(v, u) = surface < 0 ? cv::Vec3b(0, 0, 0) : texture(hit_local.x(), hit_local.y(), surface);
      depth.at<uint16_t>(v, u) = surface < 0 ? 0 : static_cast<uint16_t>(std::lround(best * 1000));  // t == z_cam
      if (plate_mask && surface == 1) plate_mask->at<uint8_t>(v, u) = 255;
    }
}

Eigen::Vector3d SyntheticScene::plate_point_local(double u, double v) const {
  const Eigen::Matrix4d T_bc = T_base_cam();
  const Eigen::Vector3d origin = T_bc.topRightCorner<3, 1>();
  const Eigen::Vector3d dir = T_bc.topLeftCorner<3, 3>() * camera().backproject(u, v, 1.0);
  const double t = (kPlateHeight - origin.z()) / dir.z();
  const Eigen::Matrix4d inv = rigid_inverse(plate_pose(0));
  return inv.topLeftCorner<3, 3>() * (origin + t * dir) + inv.topRightCorner<3, 1>();
}

Eigen::Vector3d SyntheticScene::plate_point_base(const Eigen::Vector3d& local, int frame) const {
  return geometry::transform_point(plate_pose(frame), local);
}

bool SyntheticScene::plate_point_visible(const Eigen::Vector3d& local, int frame) const {
  // Visible unless the bar covers its line of sight.
  const Eigen::Vector3d X = plate_point_base(local, frame);
  const Eigen::Vector3d origin = T_base_cam().topRightCorner<3, 1>();
  const Eigen::Vector3d dir = X - origin;
  const double t = (kBarHeight - origin.z()) / dir.z();
  const Eigen::Vector3d B = origin + t * dir;
  const Eigen::Matrix4d inv = rigid_inverse(bar_pose(frame, occlusion_begin, occlusion_end));
  const Eigen::Vector3d L = inv.topLeftCorner<3, 3>() * B + inv.topRightCorner<3, 1>();
  return !(std::abs(L.x()) <= 0.09 && std::abs(L.y()) <= 0.035);
}

}  // namespace histpol::test
