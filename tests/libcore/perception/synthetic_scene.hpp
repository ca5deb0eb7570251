// A small analytic RGB-D scene for tracker tests: a textured table, a textured plate that slides
// and turns on it, and a textured bar that passes over the plate (an occlusion) and leaves.
// Pixels are ray-cast exactly, so the true 3D position and visibility of any plate point is known.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "libcore/geometry/camera.hpp"

namespace histpol::test {

struct SyntheticScene {
  int width = 320, height = 240, frames = 40;
  int occlusion_begin = 14, occlusion_end = 22;  // frames during which the bar covers the plate
  double shake_m = 0;                            // zig-zag added to the slide (a jerky held object)
  geometry::PinholeCamera camera() const;
  Eigen::Matrix4d T_base_cam() const;            // looks down at the table from the front
  Eigen::Matrix4d plate_pose(int frame) const;   // plate frame -> base
  void render(int frame, cv::Mat& color_bgr, cv::Mat& depth_mm, cv::Mat* plate_mask = nullptr) const;
  // The true base-frame position of the plate point first seen at pixel (u, v) of frame 0.
  Eigen::Vector3d plate_point_local(double u, double v) const;
  Eigen::Vector3d plate_point_base(const Eigen::Vector3d& local, int frame) const;
  bool plate_point_visible(const Eigen::Vector3d& local, int frame) const;
};

}  // namespace histpol::test
