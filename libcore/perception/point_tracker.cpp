// The 3D tracker's per-frame loop: prediction, Lucas-Kanade, lifting, the per-object motion fit
// with depth ICP, keyframe anchoring; the steps between objects live in their own files
// (tracker_state.hpp lists them).
#include "libcore/perception/point_tracker.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <memory>
#include <optional>
#include <random>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "libcore/base/error.hpp"
#include "libcore/base/pose.hpp"
#include "libcore/perception/tracker_state.hpp"

namespace histpol::perception::detail {

Eigen::Matrix4d damped(const Eigen::Matrix4d& T, double factor) {
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(T.topLeftCorner<3, 3>()));
  Eigen::Matrix4d out = Eigen::Matrix4d::Identity();
  out.topLeftCorner<3, 3>() = Eigen::AngleAxisd(aa.angle() * factor, aa.axis()).toRotationMatrix();
  out.topRightCorner<3, 1>() = T.topRightCorner<3, 1>() * factor;
  return out;
}

}  // namespace histpol::perception::detail

namespace histpol::perception {
namespace {
constexpr double kMaxSink_m = 0.015;
}  // namespace
using detail::damped;
using detail::depth_at;
using detail::ObjectState;

std::vector<cv::Mat> OnlineTracker::State::pyramid(const cv::Mat& color) const {
  cv::Mat gray;
  cv::cvtColor(color, gray, cv::COLOR_BGR2GRAY);
  std::vector<cv::Mat> pyr;
  cv::buildOpticalFlowPyramid(gray, pyr, cv::Size(opt.lk_window_px, opt.lk_window_px), opt.lk_levels);
  return pyr;
}

const char* tracker_name(TrackerKind kind) {
  switch (kind) {
    case TrackerKind::k3d: return "3d";
    case TrackerKind::k2d: return "2d";
    case TrackerKind::kEndEffector: return "ee";
  }
  return "?";
}

TrackerKind parse_tracker(const std::string& name) {
  if (name == "3d") return TrackerKind::k3d;
  if (name == "2d") return TrackerKind::k2d;
  if (name == "ee") return TrackerKind::kEndEffector;
  throw Error("unknown tracker '" + name + "'", ErrorContext{"", {}, "tracker", "use 3d, 2d or ee"});
}

// Votes for "held by the gripper": the object's fitted motion matches the end effector's.
void OnlineTracker::State::update_attachment(ObjectState& o, const Eigen::Matrix4d& T_new, bool fitted) const {
  if (!opt.gripper_hypothesis) return;
  const Eigen::Vector3d c = geometry::transform_point(o.T, o.surface.centroid);
  const Eigen::Vector3d moved = geometry::transform_point(T_new, o.surface.centroid) - c;
  const Eigen::Vector3d with_gripper = geometry::transform_point(tcp_motion, c) - c;
  if (!tcp_moved || with_gripper.norm() < 0.004) return;  // no evidence either way
  if (fitted && (moved - with_gripper).norm() < 0.3 * with_gripper.norm() + 0.003) {
    o.attach_votes = std::min(o.attach_votes + 1, 3);
  } else if (fitted) {
    o.attach_votes = 0;
  }
  o.attached = o.attach_votes >= 2;
}

FrameTracks OnlineTracker::State::output(const TrackerFrame& f) {
  FrameTracks out;
  const Eigen::Matrix4d T_cam_base = rigid_inverse(f.T_base_cam);
  for (ObjectState& o : objects) {
    std::vector<Eigen::Vector3d> base, camera;
    std::vector<uint8_t> vis;
    for (int i = 0; i < o.num_queries; ++i) {
      Eigen::Vector3d X;
      uint8_t visible = 0;
      if (opt.kind == TrackerKind::kEndEffector) {
        X = geometry::transform_point(pose7_to_matrix(f.tcp), opt.ee_points_tcp[static_cast<size_t>(i)]);
        visible = 1;
      } else if (opt.kind == TrackerKind::k2d) {
        X = o.last_2d_points[static_cast<size_t>(i)];
        visible = o.locked[static_cast<size_t>(i)];
      } else {
        X = geometry::transform_point(o.T, o.model[static_cast<size_t>(i)]);
        const Eigen::Vector3d Xc = geometry::transform_point(T_cam_base, X);
        if (Xc.z() > 0 && o.lost_frames == 0) {
          const Eigen::Vector2d uv = cam.project(Xc);
          if (cam.in_image(uv)) {
            const double d = depth_at(f.depth, uv.x(), uv.y(), depth_scale);
            visible = d > 0 && std::abs(d - Xc.z()) < opt.visibility_depth_m;
          }
        }
      }
      base.push_back(X);
      camera.push_back(geometry::transform_point(T_cam_base, X));
      vis.push_back(visible);
    }
    out.points_base.push_back(std::move(base));
    out.points_cam.push_back(std::move(camera));
    out.visible.push_back(std::move(vis));
  }
  return out;
}

void OnlineTracker::State::track_lk(const std::vector<cv::Mat>& cur, std::vector<cv::Point2f>& from, std::vector<cv::Point2f>& to,
              std::vector<uint8_t>& ok) const {
  if (from.empty()) return;
  std::vector<uint8_t> status, back_status;
  std::vector<float> err;
  const cv::Size win(opt.lk_window_px, opt.lk_window_px);
  const cv::TermCriteria term(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03);
  cv::calcOpticalFlowPyrLK(prev_pyramid, cur, from, to, status, err, win, opt.lk_levels, term, cv::OPTFLOW_USE_INITIAL_FLOW);
  std::vector<cv::Point2f> back = from;
  cv::calcOpticalFlowPyrLK(cur, prev_pyramid, to, back, back_status, err, win, opt.lk_levels, term, cv::OPTFLOW_USE_INITIAL_FLOW);
  ok.resize(from.size());
  for (size_t i = 0; i < from.size(); ++i) {
    const cv::Point2f d = back[i] - from[i];
    ok[i] = status[i] && back_status[i] && d.dot(d) < opt.fb_max_px * opt.fb_max_px && to[i].x >= 0 && to[i].y >= 0 &&
            to[i].x <= cam.width - 1 && to[i].y <= cam.height - 1;
  }
}

// Picks the object's motion among the prediction and RANSAC hypotheses from Lucas-Kanade

// correspondences (fast manipulations outrun any prediction), then refines it with Ceres.
// `followed[i]`: point i was tracked by Lucas-Kanade (strong evidence of motion); otherwise it
// was only looked up at its predicted position (evidence for the held pose alone).
void OnlineTracker::State::update_3d(ObjectState& o, const std::vector<cv::Point2f>& tracked, const std::vector<uint8_t>& ok,
               const std::vector<uint8_t>& followed, const TrackerFrame& f, const Eigen::Matrix4d& T_pred,
               uint64_t seed, double hidden_fraction) {
  std::vector<Eigen::Vector3d> model, observed;
  std::vector<size_t> index;
  std::vector<uint8_t> strong;
  for (size_t i = 0; i < o.model.size(); ++i) {
    if (!ok[i]) continue;
    const double z = depth_at(f.depth, tracked[i].x, tracked[i].y, depth_scale);
    if (z <= 0) continue;
    model.push_back(o.model[i]);
    observed.push_back(lift(tracked[i], z, f.T_base_cam));
    index.push_back(i);
    strong.push_back(followed[i]);
  }
  auto count_inliers = [&](const Eigen::Matrix4d& T, bool strong_only = false) {
    int n = 0;
    for (size_t j = 0; j < model.size(); ++j)
      n += (!strong_only || strong[j]) && (geometry::transform_point(T, model[j]) - observed[j]).norm() < opt.inlier_m;
    return n;
  };
  // The prediction (or holding still) wins whenever a good share of the points agrees with it:
  // an occluding hand drags a few points along, never the consensus. Only when the prediction
  // has lost the consensus do RANSAC motion hypotheses compete, and one must carry a clear
  // majority (a fast manipulation moves all visible points together).
  const int n = static_cast<int>(model.size());
  const int n_strong = static_cast<int>(std::count(strong.begin(), strong.end(), uint8_t{1}));
  // Holding still is judged on all observations; continuing to move needs tracked points.
  Eigen::Matrix4d best = o.T;
  int best_count = count_inliers(o.T);
  bool moving = false;
  if (const int cont = count_inliers(T_pred, true); cont > best_count && cont >= opt.min_inliers)
    best = T_pred, best_count = cont, moving = true;
  const bool prediction_holds = best_count >= opt.min_inliers && 2 * best_count >= n;
  // A mostly covered object is held still: what moves over it is the occluder.
  if (!prediction_holds && n >= opt.min_inliers && hidden_fraction < 0.5) {
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<size_t> pick(0, model.size() - 1);
    Eigen::Matrix4d moved = best;
    int moved_count = 0;
    for (int it = 0; it < opt.ransac_iterations; ++it) {
      const size_t a = pick(rng), b = pick(rng), c = pick(rng);
      if (a == b || b == c || a == c || !strong[a] || !strong[b] || !strong[c]) continue;
      if ((model[a] - model[b]).norm() < 0.01 || (model[a] - model[c]).norm() < 0.01) continue;
      const Eigen::Matrix4d T = kabsch({model[a], model[b], model[c]}, {observed[a], observed[b], observed[c]});
      const int count = count_inliers(T, true);
      if (count > moved_count) moved = T, moved_count = count;
    }
    if (moved_count >= std::max(2 * opt.min_inliers, (3 * n_strong + 4) / 5) && moved_count > 2 * best_count)
      best = moved, best_count = moved_count, moving = true;
  }
  Eigen::Matrix4d T_new = o.T;
  std::vector<uint8_t> inlier(model.size(), 0);
  bool fitted = false;
  auto correspondences = [&](const Eigen::Matrix4d& T, std::vector<Eigen::Vector3d>& m2, std::vector<Eigen::Vector3d>& o2) {
    for (size_t j = 0; j < model.size(); ++j)
      if ((geometry::transform_point(T, model[j]) - observed[j]).norm() < opt.inlier_m) m2.push_back(model[j]), o2.push_back(observed[j]);
  };
  if (best_count >= opt.min_inliers && best_count * 10 >= n * 3) {
    std::vector<Eigen::Vector3d> m2, o2;
    correspondences(best, m2, o2);
    T_new = fit_rigid(m2, o2, best, opt.fit).T;
    // An object inside its container is not seen on the container's own wall (containment.cpp).
    fitted = !seen_on_container(o, o2);
    if (opt.depth_icp) {
      T_new = align_to_depth(o.surface, T_new, *view, m2, o2, icp_options()).T;
      // The depth vetoes a fit that puts the object where the camera sees through it (points
      // looked up on whatever now lies behind a departed object agree by chance).
      const DepthScore d = score_pose(o.surface, T_new, *view, opt.inlier_m);
      if (d.through > d.support && d.through >= opt.depth_min_support) fitted = false, T_new = o.T;
    }
  }
  if (!fitted && opt.depth_icp && moving_prediction(o.T, T_pred) && departed(o)) {
    // Lucas-Kanade lost the consensus but the depth may still show the object where it was
    // predicted to move (a fast in-gripper rotation): accept the prediction when the depth
    // confirms it.
    std::vector<Eigen::Vector3d> m2, o2;
    correspondences(T_pred, m2, o2);
    const Eigen::Matrix4d T = align_to_depth(o.surface, T_pred, *view, m2, o2, icp_options()).T;
    const DepthScore d = score_pose(o.surface, T, *view, opt.inlier_m);
    if (d.support >= std::max(opt.depth_min_support, static_cast<int>(opt.depth_min_fraction * d.in_view)) &&
        4 * d.through <= d.support)
      T_new = T, fitted = true, moving = true;
  }
  if (fitted) {
    for (size_t j = 0; j < model.size(); ++j)
      inlier[j] = (geometry::transform_point(T_new, model[j]) - observed[j]).norm() < opt.inlier_m;
    const double step = (geometry::transform_point(T_new, o.model[0]) - geometry::transform_point(o.T, o.model[0])).norm();
    fitted = step < opt.max_step_m;
    // Nothing sinks into the table: a fit that puts an object resting on it well below its
    // resting height matched its front face to the table plane. (Not for an object in the
    // gripper: its model is the surface seen at the start, which a rotation can carry lower.)
    if (fitted && opt.support_prior && o.on_table && !o.attached && detail::lowest_z(o, T_new) < o.rest_z - kMaxSink_m) fitted = false;
    // An object of distinctive colour is where the depth confirms it on pixels of its colour: a
    // fit whose confirmed points show other colours matched what lies where it was (the table
    // under a toy the hand has lifted).
    if (fitted && opt.color_redetect && o.color.distinctive()) {
      const auto [supported, colored] = color_support(o, T_new, f);
      if (supported >= opt.depth_min_support && 10 * colored < 3 * supported) fitted = false;
    }
  }
  if (fitted && o.hand_step && !moving && opt.carry_over_still_fit && opt.depth_icp) {
    // The hand carries the object, yet Lucas-Kanade holds it still: as a lid is lifted off its
    // box, points that moved less than the inlier distance, and points looked up on what it
    // stood on, agree with its old pose. The depth decides: the hand's step, refined by ICP,
    // replaces the still fit when it explains the depth clearly better. (Not for the gripper,
    // whose fingers agree with a carried pose of the shovel it scoops with.)
    const Eigen::Matrix4d T_carry = align_to_depth(o.surface, T_pred, *view, {}, {}, icp_options()).T;
    const int margin = std::max<int>(3, static_cast<int>(o.surface.points.size()) / 10);
    if (depth_support(o, T_carry) > depth_support(o, T_new) + margin) fitted = false;
  }
  bool carried = false;
  if (!fitted && ((o.attached && tcp_moved) || o.hand_step)) {
    // Hidden in the gripper or the hand: it moves with it; seen when the depth agrees.
    T_new = T_pred;
    const DepthScore d = score_pose(o.surface, T_new, *view, opt.inlier_m);
    carried = true;
    fitted = d.support >= opt.depth_min_support && 4 * d.through <= d.support;
    moving = true;
  }
  if (!fitted && !carried) {
    // Occluded or ambiguous: hold the last pose rather than extrapolate into the unknown.
    T_new = o.T;
    std::fill(inlier.begin(), inlier.end(), 0);
  }
  if (!fitted) std::fill(inlier.begin(), inlier.end(), 0);
  update_attachment(o, T_new, fitted || carried);
  o.lost_frames = fitted ? 0 : o.lost_frames + 1;
  o.velocity = fitted && moving ? damped(Eigen::Matrix4d(T_new * rigid_inverse(o.T)), opt.velocity_damping)
                                : Eigen::Matrix4d::Identity();
  o.T = T_new;
  // Inliers follow Lucas-Kanade; everything else is re-seeded at its predicted position so it
  // can be re-acquired when it comes back into view.
  const Eigen::Matrix4d T_cam_base = rigid_inverse(f.T_base_cam);
  std::fill(o.locked.begin(), o.locked.end(), 0);
  for (size_t j = 0; j < index.size(); ++j)
    if (inlier[j]) o.locked[index[j]] = 1, o.px[index[j]] = tracked[index[j]];
  for (size_t i = 0; i < o.model.size(); ++i) {
    if (o.locked[i]) continue;
    const Eigen::Vector3d Xc = geometry::transform_point(T_cam_base, geometry::transform_point(o.T, o.model[i]));
    if (Xc.z() <= 0) continue;
    const Eigen::Vector2d uv = cam.project(Xc);
    o.px[i] = cv::Point2f(static_cast<float>(std::clamp(uv.x(), 0.0, cam.width - 1.0)),
                          static_cast<float>(std::clamp(uv.y(), 0.0, cam.height - 1.0)));
  }
}

// Re-acquires a found object at pose T: its points are re-seeded at their projections and
// followed where the depth agrees.
void OnlineTracker::State::place(ObjectState& o, const Eigen::Matrix4d& T, const Eigen::Matrix4d& velocity,
                                 const TrackerFrame& f) {
  o.T = T;
  o.velocity = velocity;
  o.lost_frames = 0;
  o.key_pyramid.reset();  // the next frame starts a new keyframe
  const Eigen::Matrix4d T_cam_base = rigid_inverse(f.T_base_cam);
  for (size_t i = 0; i < o.model.size(); ++i) {
    const Eigen::Vector3d Xc = geometry::transform_point(T_cam_base, geometry::transform_point(o.T, o.model[i]));
    o.locked[i] = 0;
    if (Xc.z() <= 0) continue;
    const Eigen::Vector2d uv = cam.project(Xc);
    if (!cam.in_image(uv)) continue;
    o.px[i] = cv::Point2f(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
    const double d = depth_at(f.depth, uv.x(), uv.y(), depth_scale);
    o.locked[i] = d > 0 && std::abs(d - Xc.z()) < opt.inlier_m;
  }
}

void OnlineTracker::State::anchor_to_keyframe(ObjectState& o, const std::vector<cv::Mat>& cur, const TrackerFrame& f) {
  auto make_keyframe = [&] {
    o.key_pyramid = std::make_shared<const std::vector<cv::Mat>>(cur);
    o.key_px = o.px;
    o.key_valid = o.locked;
  };
  if (!o.key_pyramid) return make_keyframe();
  if (o.lost_frames > 0) return;  // nothing reliable to anchor; keep the keyframe for later
  const Eigen::Matrix4d T_cam_base = rigid_inverse(f.T_base_cam);
  std::vector<cv::Point2f> from, to;
  std::vector<size_t> index;
  for (size_t i = 0; i < o.model.size(); ++i) {
    if (!o.key_valid[i] || !o.locked[i]) continue;
    const Eigen::Vector3d Xc = geometry::transform_point(T_cam_base, geometry::transform_point(o.T, o.model[i]));
    if (Xc.z() <= 0) continue;
    const Eigen::Vector2d uv = cam.project(Xc);
    if (!cam.in_image(uv)) continue;
    from.push_back(o.key_px[i]);
    to.push_back(cv::Point2f(static_cast<float>(uv.x()), static_cast<float>(uv.y())));
    index.push_back(i);
  }
  int valid_keys = static_cast<int>(std::count(o.key_valid.begin(), o.key_valid.end(), uint8_t{1}));
  std::vector<Eigen::Vector3d> model, observed;
  std::vector<size_t> used;
  if (!from.empty()) {
    std::vector<uint8_t> status;
    std::vector<float> err;
    const cv::Size win(opt.lk_window_px, opt.lk_window_px);
    cv::calcOpticalFlowPyrLK(*o.key_pyramid, cur, from, to, status, err, win, opt.lk_levels,
                             cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03),
                             cv::OPTFLOW_USE_INITIAL_FLOW);
    for (size_t j = 0; j < from.size(); ++j) {
      if (!status[j]) continue;
      const double z = depth_at(f.depth, to[j].x, to[j].y, depth_scale);
      if (z <= 0) continue;
      const Eigen::Vector3d X = lift(to[j], z, f.T_base_cam);
      if ((X - geometry::transform_point(o.T, o.model[index[j]])).norm() > opt.inlier_m) continue;
      model.push_back(o.model[index[j]]);
      observed.push_back(X);
      used.push_back(j);
    }
  }
  // The keyframe is kept while it still explains most of its points; otherwise (rotation,
  // occlusion, appearance change) the current frame becomes the new keyframe.
  if (static_cast<int>(model.size()) >= opt.min_inliers && 2 * static_cast<int>(model.size()) >= valid_keys) {
    o.T = fit_rigid(model, observed, o.T, opt.fit).T;
    for (size_t j : used) o.px[index[j]] = to[j];
    if (5 * static_cast<int>(model.size()) < 4 * valid_keys) make_keyframe();
  } else {
    make_keyframe();
  }
}

OnlineTracker::OnlineTracker(const TrackerOptions& options, const geometry::PinholeCamera& camera, double depth_scale)
    : s_(std::make_unique<State>()) {
  s_->opt = options;
  RedetectOptions redetect;
  redetect.min_inliers = options.redetect_min_inliers;
  redetect.inlier_m = options.inlier_m;
  redetect.fit = options.fit;
  s_->redetector = Redetector(redetect);
  s_->cam = camera;
  s_->depth_scale = depth_scale;
}
OnlineTracker::~OnlineTracker() = default;
OnlineTracker::OnlineTracker(OnlineTracker&&) noexcept = default;

int OnlineTracker::frames_seen() const { return s_->frames; }

std::vector<std::string> OnlineTracker::object_names() const {
  std::vector<std::string> names;
  for (const auto& o : s_->objects) names.push_back(o.name);
  return names;
}

FrameTracks OnlineTracker::start(const TrackerFrame& f, const std::vector<TrackQuery>& objects) {
  State& s = *s_;
  s.objects.clear();
  s.frames = 1;
  s.color_grid_frame = -1;
  s.since_tcp_moved = 1000;
  if (f.color_bgr.cols != s.cam.width || f.color_bgr.rows != s.cam.height)
    throw Error("frame size differs from the camera's", ErrorContext{"", 0, "color", {}});
  if (s.opt.kind == TrackerKind::kEndEffector) {
    ObjectState o;
    o.name = "end_effector";
    o.num_queries = static_cast<int>(s.opt.ee_points_tcp.size());
    s.objects.push_back(std::move(o));
    return s.output(f);
  }
  cv::Mat gray;
  cv::cvtColor(f.color_bgr, gray, cv::COLOR_BGR2GRAY);
  for (const TrackQuery& q : objects) {
    ObjectState o;
    o.name = q.name;
    std::vector<cv::Point2f> pts;
    for (const cv::Point& p : q.query_px) pts.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
    o.num_queries = static_cast<int>(pts.size());
    if (s.opt.kind == TrackerKind::k3d && s.opt.support_points > 0) {
      cv::Mat mask = q.mask > 0, eroded;
      cv::erode(mask, eroded, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
      if (cv::countNonZero(eroded) > 20) mask = eroded;
      std::vector<cv::Point2f> features;
      cv::goodFeaturesToTrack(gray, features, s.opt.support_points, 0.005, 3, mask, 5);
      pts.insert(pts.end(), features.begin(), features.end());
    }
    for (const cv::Point2f& p : pts) {
      const double z = depth_at(f.depth, p.x, p.y, s.depth_scale);
      if (z <= 0 && static_cast<int>(o.model.size()) < o.num_queries)
        throw Error("query point of '" + q.name + "' has no valid depth", ErrorContext{"", 0, q.name, "sample points on valid depth"});
      if (z <= 0) continue;
      o.model.push_back(s.lift(p, z, f.T_base_cam));
      o.px.push_back(p);
      o.locked.push_back(1);
    }
    o.last_2d_points.assign(o.model.begin(), o.model.begin() + o.num_queries);
    if (s.opt.kind == TrackerKind::k3d) {
      const DepthView view{f.depth, s.depth_scale, s.cam, f.T_base_cam, rigid_inverse(f.T_base_cam)};
      o.surface = build_surface_model(q.mask, view, s.opt.surface_points);
    }
    if (s.opt.kind == TrackerKind::k3d && s.opt.color_redetect) o.color = ColorModel(s.color_frame(f), q.mask, s.color_options);
    if (s.opt.kind == TrackerKind::k3d && s.opt.redetect_every > 0) {
      const DepthView view{f.depth, s.depth_scale, s.cam, f.T_base_cam, rigid_inverse(f.T_base_cam)};
      o.appearance = s.redetector.describe(gray, q.mask, view);
    }
    if (s.opt.kind == TrackerKind::k2d) {
      o.model.resize(static_cast<size_t>(o.num_queries));
      o.px.resize(static_cast<size_t>(o.num_queries));
      o.locked.resize(static_cast<size_t>(o.num_queries));
    }
    s.objects.push_back(std::move(o));
  }
  if (s.opt.kind == TrackerKind::k3d) {
    // The table is where the lowest objects stand; objects within 2 cm of it rest on it.
    double table_z = 1e9;
    for (ObjectState& o : s.objects) {
      o.rest_z = 1e9;
      for (const Eigen::Vector3d& p : o.surface.points) o.rest_z = std::min(o.rest_z, p.z());
      table_z = std::min(table_z, o.rest_z);
    }
    for (ObjectState& o : s.objects) {
      o.on_table = o.rest_z < table_z + 0.02;
      // What it rests on, if not the table: the touching object with the highest top below it.
      double top_best = -1e9;
      for (size_t b = 0; !o.on_table && b < s.objects.size(); ++b) {
        const ObjectState& p = s.objects[b];
        if (&p == &o || p.surface.points.empty()) continue;
        double top = -1e9;
        for (const Eigen::Vector3d& m : p.surface.points) top = std::max(top, m.z());
        if (top < o.rest_z + 0.02 && top > top_best && in_contact(o.surface, Eigen::Matrix4d::Identity(), p.surface, Eigen::Matrix4d::Identity(), s.opt.contact_m))
          o.base = static_cast<int>(b), top_best = top;
      }
      o.volume = detail::object_volume(o.surface, f.T_base_cam.topRightCorner<3, 1>());
    }
    for (size_t a = 0; a < s.objects.size(); ++a)
      for (size_t b = 0; b < s.objects.size(); ++b)
        if (a != b && look_alike(s.objects[a].appearance, s.objects[b].appearance)) s.objects[a].has_twin = true;
  }
  s.prev_pyramid = s.pyramid(f.color_bgr);
  return s.output(f);
}

FrameTracks OnlineTracker::update(const TrackerFrame& f) {
  State& s = *s_;
  if (s.frames == 0) throw Error("OnlineTracker::update before start");
  ++s.frames;
  if (s.opt.kind == TrackerKind::kEndEffector) return s.output(f);
  const std::vector<cv::Mat> cur = s.pyramid(f.color_bgr);
  const Eigen::Matrix4d T_cam_base = rigid_inverse(f.T_base_cam);
  const DepthView view{f.depth, s.depth_scale, s.cam, f.T_base_cam, T_cam_base};
  s.view = &view;
  // One batched Lucas-Kanade call for the points each object followed in the previous frame.
  // A point that was hidden has no trustworthy patch in the previous frame (it showed the
  // occluder), so it is looked for at its predicted position instead: it is re-acquired when
  // the depth there agrees with the prediction.
  std::vector<cv::Point2f> to;                 // per point: where it is observed this frame
  std::vector<uint8_t> ok;                     // per point: observation usable
  std::vector<cv::Point2f> lk_from, lk_to;
  std::vector<size_t> lk_index;
  std::vector<uint8_t> predicted_hidden, was_followed;
  std::vector<Eigen::Matrix4d> predicted(s.objects.size());
  // The end effector's motion since the last frame: an object in the gripper moves with it.
  const bool tcp_valid = s.opt.gripper_hypothesis && std::abs(quaternion_norm(f.tcp) - 1) < 0.1;
  s.tcp_motion = Eigen::Matrix4d::Identity();
  if (tcp_valid) {
    const Eigen::Matrix4d tcp = pose7_to_matrix(f.tcp);
    if (s.prev_tcp_valid) s.tcp_motion = tcp * rigid_inverse(s.prev_tcp);
    s.prev_tcp = tcp;
  }
  s.tcp_moved = s.prev_tcp_valid && tcp_valid &&
                (s.tcp_motion.topRightCorner<3, 1>().norm() > 0.002 ||
                 Eigen::AngleAxisd(Eigen::Matrix3d(s.tcp_motion.topLeftCorner<3, 3>())).angle() > 0.02);
  s.prev_tcp_valid = tcp_valid;
  s.since_tcp_moved = s.tcp_moved ? 0 : std::min(s.since_tcp_moved + 1, 1000);
  const std::vector<std::optional<Eigen::Vector3d>> hand = s.occluder_motions(cur);
  for (size_t k = 0; k < s.objects.size(); ++k) {
    ObjectState& o = s.objects[k];
    predicted[k] = o.velocity * o.T;  // constant (damped) velocity
    if (s.opt.kind == TrackerKind::k3d && s.tcp_moved) {
      // Prediction candidates judged on the depth image: keep moving as before, or move with the
      // gripper (a held object rotates with it faster than Lucas-Kanade can follow). A held
      // object stays with the gripper until the depth shows it left behind (released).
      // Switching needs the depth to contradict the current prediction (it sees through it):
      // a thin object lying flat agrees with the depth wherever it slides in its plane.
      const Eigen::Matrix4d with_gripper = s.tcp_motion * o.T;
      const int keep = s.depth_support(o, predicted[k]);
      const int keep_through = score_pose(o.surface, predicted[k], view, s.opt.departure_m).through;
      const int grip = s.depth_support(o, with_gripper);
      const int margin = std::max<int>(3, static_cast<int>(o.surface.points.size()) / 10);
      if (o.attached && keep > grip + margin) o.attached = false, o.attach_votes = 0;
      if (o.attached || (grip > keep + margin && keep_through >= std::max(3, margin / 3))) predicted[k] = with_gripper;
    }
    o.hand_step = false;
    if (s.opt.kind == TrackerKind::k3d) s.predict_with_occluder(o, hand[k], predicted[k]);
    for (size_t i = 0; i < o.px.size(); ++i) {
      cv::Point2f guess = o.px[i];
      uint8_t hidden = 0, seen = 1;
      if (s.opt.kind == TrackerKind::k3d) {
        const Eigen::Vector3d Xc =
            geometry::transform_point(T_cam_base, geometry::transform_point(predicted[k], o.model[i]));
        hidden = 1;
        seen = 0;
        if (Xc.z() > 0) {
          const Eigen::Vector2d uv = s.cam.project(Xc);
          if (s.cam.in_image(uv)) {
            guess = cv::Point2f(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
            // Something nearer than the predicted surface covers the point: do not track it.
            const double d = depth_at(f.depth, uv.x(), uv.y(), s.depth_scale);
            hidden = d > 0 && d < Xc.z() - s.opt.visibility_depth_m;
            seen = d > 0 && std::abs(d - Xc.z()) < s.opt.inlier_m;
          }
        }
      }
      predicted_hidden.push_back(hidden);
      const bool follow = s.opt.kind != TrackerKind::k3d || (o.locked[i] && !hidden);
      if (follow) {
        lk_from.push_back(o.px[i]);
        lk_to.push_back(s.opt.kind == TrackerKind::k3d ? guess : o.px[i]);
        lk_index.push_back(to.size());
      }
      to.push_back(guess);
      ok.push_back(!follow && !hidden && seen);
      was_followed.push_back(follow);
    }
  }
  std::vector<uint8_t> lk_ok;
  s.track_lk(cur, lk_from, lk_to, lk_ok);
  for (size_t j = 0; j < lk_index.size(); ++j) {
    to[lk_index[j]] = lk_to[j];
    ok[lk_index[j]] = lk_ok[j];
  }
  std::vector<Eigen::Matrix4d> T_before(s.objects.size());
  for (size_t k = 0; k < s.objects.size(); ++k) T_before[k] = s.objects[k].T;
  size_t offset = 0;
  for (size_t k = 0; k < s.objects.size(); ++k) {
    ObjectState& o = s.objects[k];
    const size_t n = o.px.size();
    std::vector<cv::Point2f> tracked(to.begin() + static_cast<long>(offset), to.begin() + static_cast<long>(offset + n));
    std::vector<uint8_t> good(ok.begin() + static_cast<long>(offset), ok.begin() + static_cast<long>(offset + n));
    offset += n;
    if (s.opt.kind == TrackerKind::k3d) {
      const auto hidden = std::count(predicted_hidden.begin() + static_cast<long>(offset - n),
                                     predicted_hidden.begin() + static_cast<long>(offset), uint8_t{1});
      std::vector<uint8_t> followed(o.px.size(), 0);
      for (size_t i = 0; i < o.px.size(); ++i) followed[i] = was_followed[offset - n + i];
      s.update_3d(o, tracked, good, followed, f, predicted[k], (static_cast<uint64_t>(s.frames) << 16) ^ k,
                  static_cast<double>(hidden) / std::max<size_t>(1, n));
      if (s.opt.keyframe_anchoring) s.anchor_to_keyframe(o, cur, f);
      if (s.opt.color_redetect && o.color.distinctive() && o.lost_frames >= 1 && s.redetect_by_color(o, f)) continue;
      if (s.opt.depth_search && s.search_by_depth(o, f)) continue;
      if (s.opt.redetect_every > 0 && o.lost_frames >= 2 && s.frames % s.opt.redetect_every == 0)
        s.redetect(o, cur[0], f, (static_cast<uint64_t>(s.frames) << 20) ^ (k + 7));
      continue;
    }
    // 2D variant: follow Lucas-Kanade; read depth where it lands.
    for (size_t i = 0; i < n; ++i) {
      const double z = good[i] ? depth_at(f.depth, tracked[i].x, tracked[i].y, s.depth_scale) : 0;
      o.locked[i] = good[i] && z > 0;
      if (good[i]) o.px[i] = tracked[i];
      if (o.locked[i]) o.last_2d_points[i] = s.lift(tracked[i], z, f.T_base_cam);
    }
  }
  if (s.opt.kind == TrackerKind::k3d && s.opt.contact_motion) s.follow_contacts(T_before, f);
  if (s.opt.kind == TrackerKind::k3d)
    for (size_t k = 0; k < s.objects.size(); ++k) {
      ObjectState& o = s.objects[k];
      o.still_frames = State::moving_prediction(T_before[k], o.T) ? 0 : std::min(o.still_frames + 1, 1000);
      s.settle(o, f), o.contact_step = false;
    }
  if (s.opt.kind == TrackerKind::k3d)
    for (ObjectState& o : s.objects) s.seat(o, f);
  if (s.opt.kind == TrackerKind::k3d && s.opt.color_redetect) s.update_color_scene(f);
  if (s.opt.kind == TrackerKind::k3d && s.opt.occluder_hypothesis)
    for (ObjectState& o : s.objects) o.occluder = occluder_pixels(o.surface, o.T, view, s.occluder_options());
  s.prev_pyramid = cur;
  s.view = nullptr;
  return s.output(f);
}

}  // namespace histpol::perception
