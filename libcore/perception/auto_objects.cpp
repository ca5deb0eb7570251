// Table-plane RANSAC and Euclidean clustering with PCL.
#include "libcore/perception/auto_objects.hpp"

#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "libcore/base/error.hpp"
#include "libcore/perception/pcl_bridge.hpp"

namespace histpol::perception {

std::vector<NamedMask> auto_objects(const cv::Mat& depth, const geometry::PinholeCamera& camera, double depth_scale,
                                    const Eigen::Matrix4d& T_base_cam, const AutoObjectOptions& opt) {
  std::vector<float> cloud;
  std::vector<cv::Point> pixel;
  for (const auto& p : geometry::depth_to_points(depth, camera, depth_scale, opt.stride_px)) {
    const Eigen::Vector3d X = geometry::transform_point(T_base_cam, p.X_cam);
    if ((X.array() < opt.workspace_min.array()).any() || (X.array() > opt.workspace_max.array()).any()) continue;
    cloud.insert(cloud.end(), {static_cast<float>(X.x()), static_cast<float>(X.y()), static_cast<float>(X.z())});
    pixel.emplace_back(p.u, p.v);
  }
  const size_t points = cloud.size() / 3;
  if (points < 100) throw Error("too few depth points inside the workspace box for --auto", ErrorContext{"", 0, "workspace", "check the extrinsics or the workspace limits"});
  const pcl_bridge::Plane plane = pcl_bridge::fit_plane_ransac(cloud, opt.plane_threshold_m, 500);
  if (plane.inliers.size() < points / 10) throw Error("no table plane found for --auto", ErrorContext{"", 0, "table", {}});
  Eigen::Vector3d n(plane.coefficients[0], plane.coefficients[1], plane.coefficients[2]);
  double d = plane.coefficients[3];
  const Eigen::Vector3d cam_in_base = T_base_cam.topRightCorner<3, 1>();
  if (n.dot(cam_in_base) + d < 0) n = -n, d = -d;  // normal points towards the camera (up)
  std::vector<float> above;
  std::vector<cv::Point> above_px;
  for (size_t i = 0; i < points; ++i) {
    const Eigen::Vector3d q(cloud[3 * i], cloud[3 * i + 1], cloud[3 * i + 2]);
    const double h = n.dot(q) + d;
    if (h > opt.min_height_m && h < opt.max_height_m)
      above.insert(above.end(), {cloud[3 * i], cloud[3 * i + 1], cloud[3 * i + 2]}), above_px.push_back(pixel[i]);
  }
  const auto clusters = pcl_bridge::euclidean_clusters(above, opt.cluster_tolerance_m, opt.min_cluster_points);
  struct Cluster {
    Eigen::Vector3d centroid;
    cv::Mat mask;
  };
  std::vector<Cluster> found;
  for (const auto& c : clusters) {
    Cluster k{Eigen::Vector3d::Zero(), cv::Mat::zeros(depth.size(), CV_8U)};
    for (int i : c) {
      const size_t j = static_cast<size_t>(i);
      k.centroid += Eigen::Vector3d(above[3 * j], above[3 * j + 1], above[3 * j + 2]);
      cv::rectangle(k.mask, above_px[static_cast<size_t>(i)], above_px[static_cast<size_t>(i)] + cv::Point(opt.stride_px - 1, opt.stride_px - 1),
                    cv::Scalar(255), cv::FILLED);
    }
    k.centroid /= static_cast<double>(c.size());
    cv::morphologyEx(k.mask, k.mask, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
    k.mask &= depth > 0;
    found.push_back(std::move(k));
  }
  std::sort(found.begin(), found.end(), [](const Cluster& a, const Cluster& b) {
    return std::tie(a.centroid.x(), a.centroid.y()) < std::tie(b.centroid.x(), b.centroid.y());
  });
  std::vector<NamedMask> out;
  for (size_t i = 0; i < found.size(); ++i) out.push_back({"object_" + std::to_string(i), found[i].mask});
  return out;
}

}  // namespace histpol::perception
