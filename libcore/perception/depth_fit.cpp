// Surface model, pose scoring and projective point-to-plane ICP on depth images.
#include "libcore/perception/depth_fit.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace histpol::perception {
namespace {

// Metres at the nearest pixel, 0 when invalid or outside.
double depth_m(const DepthView& v, const Eigen::Vector2d& uv) {
  const int x = static_cast<int>(uv.x() + 0.5), y = static_cast<int>(uv.y() + 0.5);
  if (x < 0 || y < 0 || x >= v.depth.cols || y >= v.depth.rows) return 0;
  return v.depth.at<uint16_t>(y, x) / v.depth_scale;
}

Eigen::Vector3d apply(const Eigen::Matrix4d& T, const Eigen::Vector3d& X) {
  return T.topLeftCorner<3, 3>() * X + T.topRightCorner<3, 1>();
}

double huber_weight(double r, double scale) {
  const double a = std::abs(r);
  return a <= scale ? 1.0 : scale / a;
}

}  // namespace

double median_depth_m(const cv::Mat& depth, double u, double v, double scale) {
  const int x = static_cast<int>(std::lround(u)), y = static_cast<int>(std::lround(v));
  double values[9];
  int n = 0;
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const int xx = x + dx, yy = y + dy;
      if (xx < 0 || yy < 0 || xx >= depth.cols || yy >= depth.rows) continue;
      const uint16_t d = depth.at<uint16_t>(yy, xx);
      if (d) values[n++] = d / scale;
    }
  if (n == 0) return 0;
  std::nth_element(values, values + n / 2, values + n);
  return values[n / 2];
}

SurfaceModel build_surface_model(const cv::Mat& mask_u8, const DepthView& view, int max_points) {
  SurfaceModel model;
  cv::Mat mask = mask_u8 > 0, eroded;
  cv::erode(mask, eroded, cv::getStructuringElement(cv::MORPH_ELLIPSE, {7, 7}));
  if (cv::countNonZero(eroded) < 20) eroded = mask;
  const int area = cv::countNonZero(eroded);
  if (area == 0 || max_points <= 0) return model;
  const int step = std::max(1, static_cast<int>(std::sqrt(static_cast<double>(area) / max_points)));
  const int r = 2;  // normal from the neighbours 2 px away
  const Eigen::Matrix3d R_base_cam = view.T_base_cam.topLeftCorner<3, 3>();
  auto lift = [&](int u, int v) -> Eigen::Vector3d {
    if (u < 0 || v < 0 || u >= view.depth.cols || v >= view.depth.rows) return Eigen::Vector3d::Zero();
    const double z = view.depth.at<uint16_t>(v, u) / view.depth_scale;
    return z > 0 ? view.cam.backproject(u, v, z) : Eigen::Vector3d::Zero();
  };
  for (int v = step / 2; v < eroded.rows; v += step)
    for (int u = step / 2; u < eroded.cols; u += step) {
      if (!eroded.at<uint8_t>(v, u)) continue;
      const Eigen::Vector3d c = lift(u, v), xl = lift(u - r, v), xr = lift(u + r, v), yu = lift(u, v - r), yd = lift(u, v + r);
      if (c.z() <= 0 || xl.z() <= 0 || xr.z() <= 0 || yu.z() <= 0 || yd.z() <= 0) continue;
      // A depth edge inside the window: the cross product would mix two surfaces.
      const double edge = 0.01;
      if (std::abs(xl.z() - c.z()) > edge || std::abs(xr.z() - c.z()) > edge || std::abs(yu.z() - c.z()) > edge ||
          std::abs(yd.z() - c.z()) > edge)
        continue;
      Eigen::Vector3d n = (xr - xl).cross(yd - yu);
      if (n.norm() < 1e-12) continue;
      n.normalize();
      if (n.dot(c) > 0) n = -n;  // towards the camera
      model.points.push_back(apply(view.T_base_cam, c));
      model.normals.push_back(R_base_cam * n);
    }
  for (const auto& p : model.points) model.centroid += p;
  if (!model.points.empty()) model.centroid /= static_cast<double>(model.points.size());
  return model;
}

DepthScore score_pose(const SurfaceModel& model, const Eigen::Matrix4d& T, const DepthView& view, double tolerance_m) {
  DepthScore s;
  const Eigen::Matrix4d M = view.T_cam_base * T;
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  for (size_t i = 0; i < model.points.size(); ++i) {
    const Eigen::Vector3d X = apply(M, model.points[i]);
    if (X.z() <= 0 || (R * model.normals[i]).dot(X) > 0) continue;  // behind the camera or facing away
    const Eigen::Vector2d uv = view.cam.project(X);
    if (!view.cam.in_image(uv)) continue;
    const double d = depth_m(view, uv);
    if (d <= 0) continue;
    ++s.in_view;
    if (std::abs(d - X.z()) < tolerance_m) ++s.support;
    else if (d > X.z()) ++s.through;
  }
  return s;
}

bool in_contact(const SurfaceModel& a, const Eigen::Matrix4d& T_a, const SurfaceModel& b, const Eigen::Matrix4d& T_b,
                double distance_m) {
  if (a.points.empty() || b.points.empty()) return false;
  std::vector<Eigen::Vector3d> pb(b.points.size());
  for (size_t j = 0; j < b.points.size(); ++j) pb[j] = apply(T_b, b.points[j]);
  const double d2 = distance_m * distance_m;
  for (const Eigen::Vector3d& m : a.points) {
    const Eigen::Vector3d x = apply(T_a, m);
    for (const Eigen::Vector3d& y : pb)
      if ((x - y).squaredNorm() < d2) return true;
  }
  return false;
}

DepthAlignSummary align_to_depth(const SurfaceModel& model, const Eigen::Matrix4d& initial, const DepthView& view,
                                 const std::vector<Eigen::Vector3d>& point_model,
                                 const std::vector<Eigen::Vector3d>& point_observed, const DepthAlignOptions& o) {
  DepthAlignSummary out;
  Eigen::Matrix4d T = initial;
  double association = o.association_m;
  for (int it = 0; it < o.iterations; ++it) {
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    const Eigen::Matrix4d M = view.T_cam_base * T;
    const Eigen::Matrix3d R_cam = M.topLeftCorner<3, 3>(), R = T.topLeftCorner<3, 3>();
    const Eigen::Vector3d c = apply(T, model.centroid);
    int associations = 0;
    for (size_t i = 0; i < model.points.size(); ++i) {
      const Eigen::Vector3d Xc = apply(M, model.points[i]);
      if (Xc.z() <= 0 || (R_cam * model.normals[i]).dot(Xc) > 0) continue;
      const Eigen::Vector2d uv = view.cam.project(Xc);
      if (!view.cam.in_image(uv)) continue;
      const double d = depth_m(view, uv);
      if (d <= 0 || std::abs(d - Xc.z()) > association) continue;
      const Eigen::Vector3d X = apply(T, model.points[i]);
      const Eigen::Vector3d q = apply(view.T_base_cam, view.cam.backproject(uv.x(), uv.y(), d));
      const Eigen::Vector3d n = R * model.normals[i];
      const double r = n.dot(X - q);
      Eigen::Matrix<double, 6, 1> J;
      J << (X - c).cross(n), n;
      const double w = huber_weight(r, o.plane_huber_m);
      H += w * J * J.transpose();
      g += w * J * r;
      ++associations;
    }
    for (size_t i = 0; i < point_model.size(); ++i) {
      const Eigen::Vector3d X = apply(T, point_model[i]);
      const Eigen::Vector3d r = X - point_observed[i];
      Eigen::Matrix<double, 3, 6> J;
      const Eigen::Vector3d a = X - c;
      J << 0, a.z(), -a.y(), 1, 0, 0,
          -a.z(), 0, a.x(), 0, 1, 0,
          a.y(), -a.x(), 0, 0, 0, 1;
      const double w = o.point_weight * huber_weight(r.norm(), o.point_huber_m);
      H += w * J.transpose() * J;
      g += w * J.transpose() * r;
    }
    out.associations = associations;
    if (associations + 3 * static_cast<int>(point_model.size()) < 12) break;  // under-constrained
    // Levenberg damping, scaled per block so directions the geometry leaves unconstrained (a
    // plane's in-plane slide and spin) do not amplify noise into a jump.
    const double rot_scale = H.diagonal().head<3>().mean(), trans_scale = H.diagonal().tail<3>().mean();
    H.diagonal().head<3>().array() += 1e-9 + 1e-2 * rot_scale;
    H.diagonal().tail<3>().array() += 1e-9 + 1e-2 * trans_scale;
    const Eigen::Matrix<double, 6, 1> delta = -H.ldlt().solve(g);
    if (!delta.allFinite()) break;
    Eigen::Vector3d w = delta.head<3>(), v = delta.tail<3>();
    if (w.norm() > 0.2) w *= 0.2 / w.norm();  // a step stays within the association window
    if (v.norm() > 0.02) v *= 0.02 / v.norm();
    Eigen::Matrix4d step = Eigen::Matrix4d::Identity();
    const Eigen::Matrix3d dR = w.norm() > 0 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix() : Eigen::Matrix3d::Identity();
    step.topLeftCorner<3, 3>() = dR;
    step.topRightCorner<3, 1>() = c - dR * c + v;
    T = step * T;
    association = std::max(o.association_min_m, association * 0.5);
    if (w.norm() < 1e-4 && v.norm() < 1e-4) break;
  }
  out.T = T;
  return out;
}

}  // namespace histpol::perception
