// An object's surface against the depth image: a first-frame surface model (points and normals),
// a consistency score of a pose, and projective point-to-plane ICP (as KinectFusion's) that
// refines a pose on the depth together with tracked point correspondences. The 3D tracker uses
// it where Lucas-Kanade alone fails: fast in-gripper rotations, thin or weakly textured objects.
#pragma once

#include <Eigen/Core>
#include <vector>

#include <opencv2/core.hpp>

#include "libcore/geometry/camera.hpp"

namespace histpol::perception {

// Surface points of an object at frame 0 in the base frame, with outward (camera-facing) normals.
struct SurfaceModel {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3d> normals;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
};

// One depth frame as the fit sees it.
struct DepthView {
  const cv::Mat& depth;                 // CV_16U
  double depth_scale;                   // raw units per metre
  const geometry::PinholeCamera& cam;
  Eigen::Matrix4d T_base_cam;
  Eigen::Matrix4d T_cam_base;
};

// Median of the valid depths (metres) in the 3x3 neighbourhood of (u, v); 0 when none is valid.
// The median rejects the mixed pixels of depth edges and single noisy readings.
double median_depth_m(const cv::Mat& depth_u16, double u, double v, double depth_scale);
inline double median_depth_m(const DepthView& view, double u, double v) {
  return median_depth_m(view.depth, u, v, view.depth_scale);
}

// Up to `max_points` points on a regular grid over the mask (eroded by 3 px), skipping pixels
// whose neighbourhood straddles a depth edge (normals there are meaningless).
SurfaceModel build_surface_model(const cv::Mat& mask_u8, const DepthView& view, int max_points);

// For the model placed at pose T (frame-0 base -> current base): `support` points whose measured
// depth agrees within `tolerance_m`, `through` points where the camera sees beyond the predicted
// surface (the object is not there), and `in_view` front-facing points that project with depth.
// Nearer measurements are occluders and count for neither.
struct DepthScore {
  int support = 0, through = 0, in_view = 0;
};
DepthScore score_pose(const SurfaceModel& model, const Eigen::Matrix4d& T, const DepthView& view, double tolerance_m);

// Whether the two surfaces, at their poses, come within `distance_m` of each other (touch).
bool in_contact(const SurfaceModel& a, const Eigen::Matrix4d& T_a, const SurfaceModel& b, const Eigen::Matrix4d& T_b,
                double distance_m);

struct DepthAlignOptions {
  int iterations = 5;
  double association_m = 0.03;   // first iteration; halves down to `association_min_m`
  double association_min_m = 0.012;
  double plane_huber_m = 0.004;  // robust scale of point-to-plane residuals
  double point_huber_m = 0.01;   // robust scale of the tracked point correspondences
  double point_weight = 1.0;     // relative weight of a correspondence vs one plane residual
};

struct DepthAlignSummary {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  int associations = 0;          // depth residuals used in the last iteration
};

// Refines T minimising sum rho(n . (T m - q)) over projectively associated depth points q plus
// sum rho(|T p - o|) over correspondences (p: frame-0 base, o: current base), by Gauss-Newton
// on a left perturbation about the object's centroid.
DepthAlignSummary align_to_depth(const SurfaceModel& model, const Eigen::Matrix4d& initial, const DepthView& view,
                                 const std::vector<Eigen::Vector3d>& point_model,
                                 const std::vector<Eigen::Vector3d>& point_observed, const DepthAlignOptions& options = {});

}  // namespace histpol::perception
