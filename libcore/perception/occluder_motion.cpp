// Occluder pixels of an object and the occluder's median 3D displacement between two frames.
#include "libcore/perception/occluder_motion.hpp"

#include <algorithm>

namespace histpol::perception {

namespace {
Eigen::Vector3d lift(const DepthView& v, const cv::Point2f& p, double z) {
  const Eigen::Vector3d Xc = v.cam.backproject(p.x, p.y, z);
  return v.T_base_cam.topLeftCorner<3, 3>() * Xc + v.T_base_cam.topRightCorner<3, 1>();
}
}  // namespace

OccluderSample occluder_pixels(const SurfaceModel& surface, const Eigen::Matrix4d& T, const DepthView& view,
                               const OccluderOptions& o) {
  OccluderSample all;
  const Eigen::Matrix4d M = view.T_cam_base * T;
  for (const Eigen::Vector3d& m : surface.points) {
    const Eigen::Vector3d X = M.topLeftCorner<3, 3>() * m + M.topRightCorner<3, 1>();
    if (X.z() <= 0) continue;
    const Eigen::Vector2d uv = view.cam.project(X);
    if (!view.cam.in_image(uv)) continue;
    const double d = median_depth_m(view, uv.x(), uv.y());
    if (d <= 0 || d >= X.z() - o.nearer_m) continue;
    const cv::Point2f p(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
    all.px.push_back(p);
    all.X_base.push_back(lift(view, p, d));
  }
  if (static_cast<int>(all.px.size()) <= o.max_points) return all;
  OccluderSample kept;
  for (int i = 0; i < o.max_points; ++i) {
    const size_t j = all.px.size() * static_cast<size_t>(i) / static_cast<size_t>(o.max_points);
    kept.px.push_back(all.px[j]);
    kept.X_base.push_back(all.X_base[j]);
  }
  return kept;
}

std::optional<Eigen::Vector3d> occluder_translation(const OccluderSample& before, const std::vector<cv::Point2f>& to,
                                                    const std::vector<uint8_t>& ok, const DepthView& after,
                                                    const OccluderOptions& o) {
  std::vector<Eigen::Vector3d> moves;
  for (size_t i = 0; i < before.px.size(); ++i) {
    if (!ok[i]) continue;
    const double z = median_depth_m(after, to[i].x, to[i].y);
    if (z > 0) moves.push_back(lift(after, to[i], z) - before.X_base[i]);
  }
  if (static_cast<int>(moves.size()) < o.min_points) return std::nullopt;
  Eigen::Vector3d median;
  for (int a = 0; a < 3; ++a) {
    std::vector<double> c;
    for (const Eigen::Vector3d& m : moves) c.push_back(m[a]);
    std::nth_element(c.begin(), c.begin() + static_cast<long>(c.size() / 2), c.end());
    median[a] = c[c.size() / 2];
  }
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int agreeing = 0;
  for (const Eigen::Vector3d& m : moves)
    if ((m - median).norm() < o.consensus_m) sum += m, ++agreeing;
  if (agreeing < o.min_points || agreeing < o.min_agreeing * static_cast<double>(moves.size())) return std::nullopt;
  return Eigen::Vector3d(sum / agreeing);
}

}  // namespace histpol::perception
