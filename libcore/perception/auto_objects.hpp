// `--auto` object selection: the table plane by RANSAC (PCL), then Euclidean clustering of the
// points above it inside the workspace box. Each cluster is one object, named object_0, ... in
// a deterministic order (by base-frame x, then y of the cluster centroid).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "libcore/geometry/camera.hpp"
#include "libcore/perception/object_selection.hpp"

namespace histpol::perception {

struct AutoObjectOptions {
  Eigen::Vector3d workspace_min{0.15, -0.6, -0.1};  // base frame, metres
  Eigen::Vector3d workspace_max{1.0, 0.6, 0.5};
  double plane_threshold_m = 0.008;
  double min_height_m = 0.012;       // above the plane
  double max_height_m = 0.30;        // higher points (the arm) are not objects
  double cluster_tolerance_m = 0.015;
  int min_cluster_points = 40;
  int stride_px = 2;                 // depth subsampling
};

std::vector<NamedMask> auto_objects(const cv::Mat& depth_u16, const geometry::PinholeCamera& camera, double depth_scale,
                                    const Eigen::Matrix4d& T_base_cam, const AutoObjectOptions& options = {});

}  // namespace histpol::perception
