// PCL RANSAC plane fitting, Euclidean clustering and voxel-grid filtering behind plain types.
#include "libcore/perception/pcl_bridge.hpp"

#include <pcl/ModelCoefficients.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/sac_segmentation.h>

namespace histpol::perception::pcl_bridge {
namespace {
pcl::PointCloud<pcl::PointXYZ>::Ptr to_cloud(const std::vector<float>& xyz) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->reserve(xyz.size() / 3);
  for (size_t i = 0; i + 2 < xyz.size(); i += 3) cloud->push_back(pcl::PointXYZ(xyz[i], xyz[i + 1], xyz[i + 2]));
  return cloud;
}
}  // namespace

Plane fit_plane_ransac(const std::vector<float>& xyz, double threshold, int iterations) {
  const auto cloud = to_cloud(xyz);
  pcl::SACSegmentation<pcl::PointXYZ> sac;
  sac.setModelType(pcl::SACMODEL_PLANE);
  sac.setMethodType(pcl::SAC_RANSAC);
  sac.setDistanceThreshold(threshold);
  sac.setMaxIterations(iterations);
  sac.setInputCloud(cloud);
  pcl::PointIndices indices;
  pcl::ModelCoefficients coeff;
  sac.segment(indices, coeff);
  Plane p;
  for (size_t i = 0; i < 4 && i < coeff.values.size(); ++i) p.coefficients[i] = coeff.values[i];
  p.inliers = indices.indices;
  return p;
}

std::vector<std::vector<int>> euclidean_clusters(const std::vector<float>& xyz, double tolerance, int min_size) {
  std::vector<std::vector<int>> out;
  if (xyz.empty()) return out;
  const auto cloud = to_cloud(xyz);
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  tree->setInputCloud(cloud);
  pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
  ec.setClusterTolerance(tolerance);
  ec.setMinClusterSize(min_size);
  ec.setSearchMethod(tree);
  ec.setInputCloud(cloud);
  std::vector<pcl::PointIndices> clusters;
  ec.extract(clusters);
  for (auto& c : clusters) out.push_back(std::move(c.indices));
  return out;
}

std::vector<float> voxel_downsample(const std::vector<float>& xyzrgb, double leaf) {
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZRGB>);
  for (size_t i = 0; i + 5 < xyzrgb.size(); i += 6) {
    pcl::PointXYZRGB q;
    q.x = xyzrgb[i], q.y = xyzrgb[i + 1], q.z = xyzrgb[i + 2];
    q.r = static_cast<uint8_t>(xyzrgb[i + 3] * 255.f + 0.5f);
    q.g = static_cast<uint8_t>(xyzrgb[i + 4] * 255.f + 0.5f);
    q.b = static_cast<uint8_t>(xyzrgb[i + 5] * 255.f + 0.5f);
    cloud->push_back(q);
  }
  pcl::PointCloud<pcl::PointXYZRGB> down;
  pcl::VoxelGrid<pcl::PointXYZRGB> grid;
  grid.setInputCloud(cloud);
  const float v = static_cast<float>(leaf);
  grid.setLeafSize(v, v, v);
  grid.filter(down);
  std::vector<float> out;
  out.reserve(down.size() * 6);
  for (const auto& q : down) out.insert(out.end(), {q.x, q.y, q.z, q.r / 255.f, q.g / 255.f, q.b / 255.f});
  return out;
}

}  // namespace histpol::perception::pcl_bridge
