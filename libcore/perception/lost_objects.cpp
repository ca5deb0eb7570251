// Re-detection of lost objects: where the tracker searches the frame for an object it lost.
#include "libcore/perception/tracker_state.hpp"

#include <opencv2/imgproc.hpp>

namespace histpol::perception {
using detail::damped;
using detail::depth_at;
using detail::ObjectState;

// A lost object is searched for in the whole frame (redetection.hpp) and re-placed there.
// Pixels the other tracked objects explain are not candidates: identical objects (the Guess
// boxes and lids) would otherwise re-detect this one on its twin.
void OnlineTracker::State::redetect(ObjectState& o, const cv::Mat& gray, const TrackerFrame& f, uint64_t seed) {
  if (o.appearance.descriptors.rows < opt.redetect_min_inliers) return;
  const auto T = redetector.find(o.appearance, gray, frames, explained_pixels(o, f), *view, seed);
  if (!T) return;
  // An object with a look-alike is only re-detected near where it was lost: far away the match
  // is as likely its twin (the Guess boxes after a shuffle), and a wrong identity is worse
  // than a lost track.
  const double jump = (geometry::transform_point(*T, o.surface.centroid) - geometry::transform_point(o.T, o.surface.centroid)).norm();
  if (o.has_twin && jump > opt.twin_redetect_radius_m) return;
  place(o, *T, Eigen::Matrix4d::Identity(), f);
}

// Pixels covered by the other objects that are currently tracked: their surface points that the
// depth confirms, each widened to a disk the size of the model's sampling step.
cv::Mat OnlineTracker::State::explained_pixels(const ObjectState& self, const TrackerFrame& f) const {
  cv::Mat mask = cv::Mat::zeros(cam.height, cam.width, CV_8U);
  const Eigen::Matrix4d T_cam_base = rigid_inverse(f.T_base_cam);
  for (const ObjectState& other : objects) {
    if (&other == &self || other.lost_frames > 0) continue;
    const Eigen::Matrix4d M = T_cam_base * other.T;
    const int radius = std::max(3, static_cast<int>(std::sqrt(1.5 * cam.width * cam.height / 1e4)));
    for (const Eigen::Vector3d& m : other.surface.points) {
      const Eigen::Vector3d Xc = geometry::transform_point(M, m);
      if (Xc.z() <= 0) continue;
      const Eigen::Vector2d uv = cam.project(Xc);
      if (!cam.in_image(uv)) continue;
      const double d = depth_at(f.depth, uv.x(), uv.y(), depth_scale);
      if (d <= 0 || std::abs(d - Xc.z()) > opt.inlier_m) continue;
      cv::circle(mask, {static_cast<int>(uv.x() + 0.5), static_cast<int>(uv.y() + 0.5)}, radius, 255, cv::FILLED);
    }
  }
  return mask;
}

}  // namespace histpol::perception
