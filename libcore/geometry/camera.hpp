// The pinhole camera: pixel (u, v) with depth z (metres, along the optical axis) lifts to
// X = ((u - cx) z / fx, (v - cy) z / fy, z) in the camera frame (x right, y down, z forward, the
// OpenCV / RealSense convention), and projects back exactly.
#pragma once

#include <Eigen/Core>
#include <vector>

#include <opencv2/core.hpp>

namespace histpol::geometry {

struct PinholeCamera {
  double fx = 1, fy = 1, cx = 0, cy = 0;
  int width = 0, height = 0;

  static PinholeCamera from_K(const Eigen::Matrix3d& K, int width, int height);
  Eigen::Vector3d backproject(double u, double v, double depth_m) const {
    return {(u - cx) * depth_m / fx, (v - cy) * depth_m / fy, depth_m};
  }
  Eigen::Vector2d project(const Eigen::Vector3d& X_cam) const {
    return {fx * X_cam.x() / X_cam.z() + cx, fy * X_cam.y() / X_cam.z() + cy};
  }
  bool in_image(const Eigen::Vector2d& uv) const {
    return uv.x() >= 0 && uv.y() >= 0 && uv.x() <= width - 1 && uv.y() <= height - 1;
  }
};

struct LiftedPoint {
  Eigen::Vector3d X_cam;
  int u = 0, v = 0;
};

// Every `stride`-th valid pixel of a 16-bit depth image, lifted to the camera frame
// (depth_m = value / depth_scale; zero means no depth).
std::vector<LiftedPoint> depth_to_points(const cv::Mat& depth_u16, const PinholeCamera& camera, double depth_scale,
                                         int stride = 1);

// Applies T_a_b to points in frame b.
Eigen::Vector3d transform_point(const Eigen::Matrix4d& T_a_b, const Eigen::Vector3d& X_b);

}  // namespace histpol::geometry
