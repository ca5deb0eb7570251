// Policy inputs from a camera frame and a track history (shared by training and deployment).
#include "libcore/dataset/observation.hpp"

#include <opencv2/imgproc.hpp>

#include "libcore/perception/pcl_bridge.hpp"

namespace histpol::dataset {

cv::Mat image_observation(const cv::Mat& color_bgr, int width, int height) {
  cv::Mat small;
  cv::resize(color_bgr, small, {width, height}, 0, 0, cv::INTER_AREA);
  return small;
}

std::vector<float> cloud_observation(const cv::Mat& color, const cv::Mat& depth, const geometry::PinholeCamera& camera,
                                     double depth_scale, const Eigen::Matrix4d& T_base_cam, const Normalization& n,
                                     double voxel_m, int stride_px) {
  std::vector<float> cloud;
  for (const auto& p : geometry::depth_to_points(depth, camera, depth_scale, stride_px)) {
    const Eigen::Vector3d X = geometry::transform_point(T_base_cam, p.X_cam);
    if (!n.in_crop_box(X)) continue;
    const cv::Vec3b c = color.at<cv::Vec3b>(p.v, p.u);
    cloud.insert(cloud.end(), {static_cast<float>(X.x()), static_cast<float>(X.y()), static_cast<float>(X.z()), c[2] / 255.f,
                               c[1] / 255.f, c[0] / 255.f});
  }
  return perception::pcl_bridge::voxel_downsample(cloud, voxel_m);
}

TrackFeatures track_features(const TrackHistoryView& v, int64_t history, const Normalization& norm, const Eigen::Matrix4d& T_aug) {
  TrackFeatures f;
  const Eigen::Matrix3d R = T_aug.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T_aug.topRightCorner<3, 1>();
  const size_t tracks = static_cast<size_t>(v.num_objects) * v.points_per_object;
  f.displacement.reserve(tracks * history * 3);
  f.visible.reserve(tracks * history);
  f.last_position.reserve(tracks * 3);
  for (size_t track = 0; track < tracks; ++track) {
    const int64_t base = static_cast<int64_t>(track) * v.frames;
    auto at = [&](int64_t frame) {
      const float* p = v.points + (base + frame) * 3;
      return Eigen::Vector3d(p[0], p[1], p[2]);
    };
    const Eigen::Vector3d p0 = at(0);
    for (int64_t frame = 0; frame < history; ++frame) {
      const Eigen::Vector3d q = norm.normalize_relative_track(R * (at(frame) - p0));
      f.displacement.insert(f.displacement.end(), {static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z())});
      f.visible.push_back(v.visible[base + frame]);
    }
    const Eigen::Vector3d last = norm.normalize_position(R * at(history - 1) + t).cwiseMax(-1.0).cwiseMin(1.0);
    for (int i = 0; i < 3; ++i) f.last_position.push_back(static_cast<float>(last[i]));
  }
  return f;
}

}  // namespace histpol::dataset
