// Table-plane RANSAC and Euclidean clustering with PCL.
#include "libcore/perception/auto_objects.hpp"

#include <pcl/ModelCoefficients.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "libcore/base/error.hpp"

namespace histpol::perception {

std::vector<NamedMask> auto_objects(const cv::Mat& depth, const geometry::PinholeCamera& camera, double depth_scale,
                                    const Eigen::Matrix4d& T_base_cam, const AutoObjectOptions& opt) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  std::vector<cv::Point> pixel;
  for (const auto& p : geometry::depth_to_points(depth, camera, depth_scale, opt.stride_px)) {
    const Eigen::Vector3d X = geometry::transform_point(T_base_cam, p.X_cam);
    if ((X.array() < opt.workspace_min.array()).any() || (X.array() > opt.workspace_max.array()).any()) continue;
    cloud->push_back(pcl::PointXYZ(static_cast<float>(X.x()), static_cast<float>(X.y()), static_cast<float>(X.z())));
    pixel.emplace_back(p.u, p.v);
  }
  if (cloud->size() < 100) throw Error("too few depth points inside the workspace box for --auto", ErrorContext{"", 0, "workspace", "check the extrinsics or the workspace limits"});
  pcl::SACSegmentation<pcl::PointXYZ> sac;
  sac.setModelType(pcl::SACMODEL_PLANE);
  sac.setMethodType(pcl::SAC_RANSAC);
  sac.setDistanceThreshold(opt.plane_threshold_m);
  sac.setMaxIterations(500);
  sac.setInputCloud(cloud);
  pcl::PointIndices plane;
  pcl::ModelCoefficients coeff;
  sac.segment(plane, coeff);
  if (plane.indices.size() < cloud->size() / 10) throw Error("no table plane found for --auto", ErrorContext{"", 0, "table", {}});
  Eigen::Vector3d n(coeff.values[0], coeff.values[1], coeff.values[2]);
  double d = coeff.values[3];
  const Eigen::Vector3d cam_in_base = T_base_cam.topRightCorner<3, 1>();
  if (n.dot(cam_in_base) + d < 0) n = -n, d = -d;  // normal points towards the camera (up)
  pcl::PointCloud<pcl::PointXYZ>::Ptr above(new pcl::PointCloud<pcl::PointXYZ>);
  std::vector<cv::Point> above_px;
  for (size_t i = 0; i < cloud->size(); ++i) {
    const auto& q = (*cloud)[i];
    const double h = n.dot(Eigen::Vector3d(q.x, q.y, q.z)) + d;
    if (h > opt.min_height_m && h < opt.max_height_m) above->push_back(q), above_px.push_back(pixel[i]);
  }
  std::vector<pcl::PointIndices> clusters;
  if (!above->empty()) {
    pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
    tree->setInputCloud(above);
    pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
    ec.setClusterTolerance(opt.cluster_tolerance_m);
    ec.setMinClusterSize(opt.min_cluster_points);
    ec.setSearchMethod(tree);
    ec.setInputCloud(above);
    ec.extract(clusters);
  }
  struct Cluster {
    Eigen::Vector3d centroid;
    cv::Mat mask;
  };
  std::vector<Cluster> found;
  for (const auto& c : clusters) {
    Cluster k{Eigen::Vector3d::Zero(), cv::Mat::zeros(depth.size(), CV_8U)};
    for (int i : c.indices) {
      const auto& q = (*above)[static_cast<size_t>(i)];
      k.centroid += Eigen::Vector3d(q.x, q.y, q.z);
      cv::rectangle(k.mask, above_px[static_cast<size_t>(i)], above_px[static_cast<size_t>(i)] + cv::Point(opt.stride_px - 1, opt.stride_px - 1),
                    cv::Scalar(255), cv::FILLED);
    }
    k.centroid /= static_cast<double>(c.indices.size());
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
