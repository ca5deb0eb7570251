// Re-detection of lost objects: where the tracker searches the frame for an object it lost.
#include "libcore/perception/tracker_state.hpp"

#include <algorithm>
#include <opencv2/imgproc.hpp>

namespace histpol::perception {
using detail::damped;
using detail::depth_at;
using detail::lowest_z;
using detail::ObjectState;

// A lost object is searched for in the whole frame (redetection.hpp) and re-placed there.
// Pixels the other tracked objects explain are not candidates: identical objects (the Guess
// boxes and lids) would otherwise re-detect this one on its twin.
void OnlineTracker::State::redetect(ObjectState& o, const cv::Mat& gray, const TrackerFrame& f, uint64_t seed) {
  if (o.appearance.descriptors.rows < opt.redetect_min_inliers) return;
  const cv::Mat explained = explained_pixels(o, f);
  const auto T = redetector.find(o.appearance, gray, frames, explained, *view, seed);
  if (!T) return;
  // Nor is it placed over another tracked object: with a third of its surface on pixels another
  // one explains, the match is that object, or a twin's keypoints next to it.
  int in_view = 0, taken = 0;
  for (const Eigen::Vector3d& m : o.surface.points) {
    const Eigen::Vector3d Xc = geometry::transform_point(view->T_cam_base, geometry::transform_point(*T, m));
    if (Xc.z() <= 0) continue;
    const Eigen::Vector2d uv = cam.project(Xc);
    if (!cam.in_image(uv)) continue;
    ++in_view;
    taken += explained.at<uint8_t>(static_cast<int>(uv.y()), static_cast<int>(uv.x())) != 0;
  }
  if (in_view == 0 || 3 * taken > in_view) return;
  // An object with a look-alike is only re-detected near where it was lost: far away the match
  // is as likely its twin (the Guess boxes after a shuffle), and a wrong identity is worse
  // than a lost track.
  const double jump = (geometry::transform_point(*T, o.surface.centroid) - geometry::transform_point(o.T, o.surface.centroid)).norm();
  if ((o.has_twin || contained(o)) && jump > opt.twin_redetect_radius_m) return;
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

const cv::Mat& OnlineTracker::State::color_frame(const TrackerFrame& f) {
  if (color_grid_frame != frames) color_grid_cache = color_grid(f.color_bgr, color_options), color_grid_frame = frames;
  return color_grid_cache;
}

// A lost object of distinctive colour (the toy the hand carries, or drops into a box) is looked
// for as the largest blob of its colour that no other tracked object explains: the blob's 3D
// median places the object's surface centroid, ICP on the depth refines the pose, and the depth
// must support it as for any depth-only fit.
bool OnlineTracker::State::redetect_by_color(ObjectState& o, const TrackerFrame& f) {
  // Covered where it was (nothing seen through its last pose): it is most likely still there,
  // under the occluder, and a blob of its colour is only the part that peeks out.
  if (!departed(o)) return false;
  const std::vector<cv::Point2f> blob = o.color.find(color_frame(f), explained_pixels(o, f));
  std::vector<double> xs, ys, zs;
  for (const cv::Point2f& p : blob) {
    const double z = depth_at(f.depth, p.x, p.y, depth_scale);
    if (z <= 0) continue;
    const Eigen::Vector3d X = lift(p, z, f.T_base_cam);
    xs.push_back(X.x()), ys.push_back(X.y()), zs.push_back(X.z());
  }
  if (static_cast<int>(xs.size()) < color_options.min_blob_px) return false;
  auto median = [](std::vector<double>& v) {
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  const Eigen::Vector3d seen(median(xs), median(ys), median(zs));
  // An object inside a container comes out of that container, not elsewhere.
  if (contained(o) && (seen - geometry::transform_point(o.T, o.surface.centroid)).norm() > opt.twin_redetect_radius_m) return false;
  // The blob shows the part of the object in view now, its surface model the part seen in the
  // first frame, so their centroids differ by up to the object's size: the pose is searched on a
  // grid of translations around the blob and scored by the surface points that the depth
  // confirms on pixels of the object's colour, minus those the camera sees through.
  const cv::Mat& grid = color_frame(f);
  const Eigen::Matrix4d T_cam_base = rigid_inverse(f.T_base_cam);
  auto score = [&](const Eigen::Matrix4d& T, int* colored) {
    int on_color = 0, through = 0;
    for (size_t i = 0; i < o.surface.points.size(); ++i) {
      const Eigen::Vector3d Xc = geometry::transform_point(T_cam_base, geometry::transform_point(T, o.surface.points[i]));
      if (Xc.z() <= 0) continue;
      const Eigen::Vector2d uv = cam.project(Xc);
      if (!cam.in_image(uv)) continue;
      const double z = depth_at(f.depth, uv.x(), uv.y(), depth_scale);
      if (z <= 0) continue;
      if (z > Xc.z() + opt.inlier_m) ++through;
      else if (std::abs(z - Xc.z()) < opt.inlier_m) on_color += o.color.matches(grid, uv.x(), uv.y());
    }
    if (colored) *colored = on_color;
    return on_color - through;
  };
  Eigen::Matrix4d base = o.T;
  base.topRightCorner<3, 1>() += seen - geometry::transform_point(o.T, o.surface.centroid);
  Eigen::Matrix4d best = base;
  int best_score = -1000000;
  constexpr double kStep = 0.01;
  for (int dx = -3; dx <= 3; ++dx)
    for (int dy = -3; dy <= 3; ++dy)
      for (int dz = -3; dz <= 3; ++dz) {
        Eigen::Matrix4d T = base;
        T.topRightCorner<3, 1>() += kStep * Eigen::Vector3d(dx, dy, dz);
        if (o.on_table && lowest_z(o, T) < o.rest_z - kStep) continue;  // nothing sinks into the table
        if (const int s = score(T, nullptr); s > best_score) best_score = s, best = T;
      }
  const Eigen::Matrix4d refined = align_to_depth(o.surface, best, *view, {}, {}, icp_options()).T;
  if (score(refined, nullptr) >= best_score) best = refined;
  int colored = 0;
  score(best, &colored);
  const DepthScore d = score_pose(o.surface, best, *view, opt.inlier_m);
  if (colored < std::max(3, opt.depth_min_support / 3) || d.support < opt.depth_min_support || 4 * d.through > d.support) return false;
  place(o, best, Eigen::Matrix4d::Identity(), f);
  o.hand_carried = false;  // it is where its colour is seen, not where the hand's motion would take it
  return true;
}

// An object standing on the table that the depth shows gone from its pose (lost, or fitted where the camera sees
// through it; carried off without a motion the tracker could follow: a box the hand lifts by its
// lid, whose stripes give Lucas-Kanade nothing along the motion) is looked for nearby: translations on a coarse then a fine grid around the
// last pose, scored by the surface points the depth confirms minus twice those it sees through,
// then ICP. The search stays within one frame's reach, so a look-alike farther away is not taken.
bool OnlineTracker::State::search_by_depth(ObjectState& o, const TrackerFrame& f) {
  // Only objects standing on the table: one lying on another (a lid on a box) agrees with the
  // surface under it wherever it slides, and the search would slide it.
  if (!o.on_table || contained(o) || static_cast<int>(o.surface.points.size()) < 4 * opt.depth_min_support || !departed(o))
    return false;
  auto score = [&](const Eigen::Matrix4d& T) {
    if (opt.support_prior && o.on_table && lowest_z(o, T) < o.rest_z - 0.015) return -1000000;
    const DepthScore d = score_pose(o.surface, T, *view, opt.inlier_m);
    return d.support - 2 * d.through;
  };
  Eigen::Matrix4d best = o.T;
  int best_score = score(o.T);
  const int own = best_score;
  for (const double step : {opt.depth_search_m / 2, opt.depth_search_m / 6}) {
    const Eigen::Matrix4d center = best;
    for (int dx = -2; dx <= 2; ++dx)
      for (int dy = -2; dy <= 2; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          Eigen::Matrix4d T = center;
          T.topRightCorner<3, 1>() += step * Eigen::Vector3d(dx, dy, dz);
          if (const int s = score(T); s > best_score) best_score = s, best = T;
        }
  }
  const Eigen::Matrix4d refined = align_to_depth(o.surface, best, *view, {}, {}, icp_options()).T;
  if (score(refined) >= best_score) best = refined, best_score = score(refined);
  const DepthScore d = score_pose(o.surface, best, *view, opt.inlier_m);
  const int margin = std::max<int>(opt.depth_min_support, static_cast<int>(o.surface.points.size()) / 5);
  if (best_score < own + margin || d.support < std::max(opt.depth_min_support, static_cast<int>(opt.depth_min_fraction * d.in_view)) ||
      4 * d.through > d.support)
    return false;
  // An object of distinctive colour must not trade its colour for depth: the depth alone finds a
  // toy-sized surface wherever something stands (a box's wall, the hand), so the new pose must
  // show at least as many depth-confirmed points of its colour as the current one (a lost
  // object's current pose may show none, and then any pose the depth supports may be taken).
  if (opt.color_redetect && o.color.distinctive() && color_support(o, best, f).second < color_support(o, o.T, f).second) return false;
  place(o, best, Eigen::Matrix4d::Identity(), f);
  return true;
}

// Of the surface points the depth confirms at pose T, how many show the object's colour.
std::pair<int, int> OnlineTracker::State::color_support(const ObjectState& o, const Eigen::Matrix4d& T, const TrackerFrame& f) {
  const cv::Mat& grid = color_frame(f);
  int supported = 0, colored = 0;
  for (const Eigen::Vector3d& m : o.surface.points) {
    const Eigen::Vector3d Xc = geometry::transform_point(view->T_cam_base, geometry::transform_point(T, m));
    if (Xc.z() <= 0) continue;
    const Eigen::Vector2d uv = cam.project(Xc);
    if (!cam.in_image(uv)) continue;
    const double z = depth_at(f.depth, uv.x(), uv.y(), depth_scale);
    if (z <= 0 || std::abs(z - Xc.z()) >= opt.inlier_m) continue;
    ++supported;
    colored += o.color.matches(grid, uv.x(), uv.y());
  }
  return {supported, colored};
}

// The scene's colours are learnt while every object with a colour model is tracked (a lost one
// may be in view anywhere), outside all objects' surfaces.
void OnlineTracker::State::update_color_scene(const TrackerFrame& f) {
  constexpr int kEveryFrames = 5;
  if (frames % kEveryFrames != 0) return;
  bool any = false;
  for (const ObjectState& o : objects) {
    if (o.color.distinctive() && o.lost_frames > 0) return;
    any = any || o.color.distinctive();
  }
  if (!any) return;
  cv::Mat exclude = cv::Mat::zeros(cam.height, cam.width, CV_8U);
  const Eigen::Matrix4d T_cam_base = rigid_inverse(f.T_base_cam);
  const int radius = 2 * std::max(3, static_cast<int>(std::sqrt(1.5 * cam.width * cam.height / 1e4)));
  for (const ObjectState& o : objects)
    for (const Eigen::Vector3d& m : o.surface.points) {
      const Eigen::Vector3d Xc = geometry::transform_point(T_cam_base, geometry::transform_point(o.T, m));
      if (Xc.z() <= 0) continue;
      const Eigen::Vector2d uv = cam.project(Xc);
      cv::circle(exclude, {static_cast<int>(uv.x() + 0.5), static_cast<int>(uv.y() + 0.5)}, radius, 255, cv::FILLED);
    }
  const cv::Mat& grid = color_frame(f);
  for (ObjectState& o : objects) o.color.update_scene(grid, exclude);
}

}  // namespace histpol::perception
