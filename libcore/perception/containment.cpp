// Containment: a lost object hidden inside another one (the toy in its closed box) rides with it.
#include "libcore/perception/tracker_state.hpp"
#include <algorithm>

namespace histpol::perception {
using detail::damped;
using detail::depth_at;
using detail::ObjectState;

namespace {
constexpr size_t kMaxCoverSamples = 16;
constexpr double kStill_m = 0.01, kStill_rad = 0.1;

// The container moved less than a few jitters since T_from (its surface centroid, and its
// rotation: T's own translation moves with any rotation about the distant base origin).
bool still(const SurfaceModel& surface, const Eigen::Matrix4d& T_from, const Eigen::Matrix4d& T_to) {
  const Eigen::Vector3d moved = geometry::transform_point(T_to, surface.centroid) - geometry::transform_point(T_from, surface.centroid);
  const Eigen::Matrix3d R = T_to.topLeftCorner<3, 3>() * T_from.topLeftCorner<3, 3>().transpose();
  return moved.norm() < kStill_m && Eigen::AngleAxisd(R).angle() < kStill_rad;
}
constexpr double kVolumeMargin_m = 0.02, kHeightMargin_m = 0.01, kBelowMargin_m = 0.015;
}  // namespace

namespace detail {
ObjectVolume object_volume(const SurfaceModel& surface, const Eigen::Vector3d& camera_base) {
  ObjectVolume v;
  if (surface.points.empty()) return v;
  const Eigen::Vector2d away = surface.centroid.head<2>() - camera_base.head<2>();
  if (away.norm() > 1e-6) v.u_dir = away.normalized();
  const Eigen::Vector2d across(-v.u_dir.y(), v.u_dir.x());
  v.u_min = v.v_min = v.z_min = 1e9;
  v.u_max = v.v_max = v.z_max = -1e9;
  for (const Eigen::Vector3d& m : surface.points) {
    const double u = v.u_dir.dot(m.head<2>()), w = across.dot(m.head<2>());
    v.u_min = std::min(v.u_min, u), v.u_max = std::max(v.u_max, u);
    v.v_min = std::min(v.v_min, w), v.v_max = std::max(v.v_max, w);
    v.z_min = std::min(v.z_min, m.z()), v.z_max = std::max(v.z_max, m.z());
  }
  v.u_max = std::max(v.u_max, v.u_min + (v.v_max - v.v_min));
  return v;
}
}  // namespace detail

// How a covering object can carry the lost object `o` along (not merely stand in front of it), in
// the container's frame-0 coordinates, with margins for the jitter of both tracks:
// - kInside: `o` lies inside its volume: no taller than it, its surface centroid within its
//   extents, not reaching below its bottom (the toy in its box; a lid, a centimetre thick with a
//   knob, holds no toy wherever the lid's track is);
// - kBeneath: `o` lies under its footprint with its top at the other's bottom, touching it (the box
//   under its lid, which the hand lifts by the lid).
OnlineTracker::State::Hold OnlineTracker::State::hold_of(const ObjectState& o, const ObjectState& container,
                                                         const Eigen::Matrix4d& T_container) const {
  const detail::ObjectVolume& v = container.volume;
  const Eigen::Matrix4d T = rigid_inverse(T_container) * o.T;
  const Eigen::Vector3d c = geometry::transform_point(T, o.surface.centroid);
  const double u = v.u_dir.dot(c.head<2>()), w = Eigen::Vector2d(-v.u_dir.y(), v.u_dir.x()).dot(c.head<2>());
  const bool over = u > v.u_min - kVolumeMargin_m && u < v.u_max + kVolumeMargin_m && w > v.v_min - kVolumeMargin_m &&
                    w < v.v_max + kVolumeMargin_m;
  if (!over) return Hold::kNone;
  const double height = o.volume.z_max - o.volume.z_min, lowest = detail::lowest_z(o, T);
  if (height <= v.z_max - v.z_min && c.z() > v.z_min - kHeightMargin_m && c.z() < v.z_max + kHeightMargin_m &&
      lowest > v.z_min - kBelowMargin_m)
    return Hold::kInside;
  if (lowest + height < v.z_min + kHeightMargin_m && in_contact(o.surface, o.T, container.surface, T_container, opt.contact_m))
    return Hold::kBeneath;
  return Hold::kNone;
}

// Of the observed points of a contained object, whether most lie on its container's surface: the
// depth that "agrees" with the object there is the container's wall in front of it (its track
// a centimetre or two too near the camera), not the object seen again.
bool OnlineTracker::State::seen_on_container(const ObjectState& o, const std::vector<Eigen::Vector3d>& observed) const {
  if (!opt.containment_volume || !contained(o) || o.container_hold != Hold::kInside || observed.empty()) return false;
  const ObjectState& p = objects[static_cast<size_t>(o.container)];
  std::vector<Eigen::Vector3d> wall;
  wall.reserve(p.surface.points.size());
  for (const Eigen::Vector3d& m : p.surface.points) wall.push_back(geometry::transform_point(p.T, m));
  const double near2 = opt.inlier_m * opt.inlier_m;
  size_t on = 0;
  for (const Eigen::Vector3d& X : observed)
    on += std::any_of(wall.begin(), wall.end(), [&](const Eigen::Vector3d& W) { return (W - X).squaredNorm() < near2; });
  return 2 * on >= observed.size();
}

// Where the object at its pose is not seen: the measured 3D points in front of (or, for an
// object of distinctive colour, at the depth of but not showing) its in-view surface. The toy
// dropped into a box lies right behind the box's front wall, which the depth alone takes for the
// toy; its colour tells them apart.
OnlineTracker::State::Cover OnlineTracker::State::cover_of(const ObjectState& o, const TrackerFrame& f) {
  Cover c;
  const bool by_color = opt.color_redetect && o.color.distinctive();
  const cv::Mat* grid = by_color ? &color_frame(f) : nullptr;
  std::vector<Eigen::Vector3d> all;
  for (const Eigen::Vector3d& m : o.surface.points) {
    const Eigen::Vector3d Xc = geometry::transform_point(view->T_cam_base, geometry::transform_point(o.T, m));
    if (Xc.z() <= 0) continue;
    const Eigen::Vector2d uv = cam.project(Xc);
    if (!cam.in_image(uv)) continue;
    const double z = depth_at(f.depth, uv.x(), uv.y(), depth_scale);
    if (z <= 0) continue;
    ++c.in_view;
    if (z > Xc.z() + opt.inlier_m) {
      ++c.through;
      continue;
    }
    const bool agrees = std::abs(z - Xc.z()) < opt.inlier_m;
    if (agrees && (!grid || o.color.matches(*grid, uv.x(), uv.y()))) {
      ++c.seen;
      continue;
    }
    all.push_back(lift(cv::Point2f(static_cast<float>(uv.x()), static_cast<float>(uv.y())), z, view->T_base_cam));
  }
  const size_t step = std::max<size_t>(1, (all.size() + kMaxCoverSamples - 1) / kMaxCoverSamples);
  for (size_t i = 0; i < all.size(); i += step) c.X_base.push_back(all[i]);
  c.covered = static_cast<int>(all.size());
  return c;
}

// Its container is the object whose surface covers most of it while both stand still for a few
// frames (it is kept until the object is seen again); an object merely passing in front (a lid
// the hand carries over a box) is moving all the while and never becomes one. It stays lost (its
// points invisible) until it is seen again.
void OnlineTracker::State::follow_occluding_object(ObjectState& o, const std::vector<Eigen::Matrix4d>& T_before,
                                                   const TrackerFrame& f) {
  // Once established, the object keeps its pose relative to the container, whatever covers it
  // this frame (the hand that lifts the box covers the object inside too, the lid on top may
  // cover it more than the box) and however the container's own track moves (held, carried,
  // lost and found again).
  if (contained(o)) {
    const Eigen::Matrix4d T = objects[static_cast<size_t>(o.container)].T * o.in_container;
    if (moving_prediction(o.T, T)) o.T = T, o.contact_step = true;
    return;
  }
  int cover = -1;
  Hold hold = Hold::kNone;
  const Cover c = cover_of(o, f);
  // Covered where it is: not partly seen (still there), not seen through (already gone).
  if (c.X_base.size() >= 4 && c.in_view > 0 && c.seen <= std::max(2, c.in_view / 10) && 5 * c.covered >= 4 * c.in_view) {
    size_t most = 0;
    for (size_t b = 0; b < objects.size(); ++b) {
      const ObjectState& p = objects[b];
      if (&p == &o || p.lost_frames > 0) continue;
      const Hold h = opt.containment_volume ? hold_of(o, p, T_before[b]) : Hold::kInside;
      if (h == Hold::kNone || h < hold) continue;
      size_t on_p = 0;
      for (const Eigen::Vector3d& X : c.X_base) {
        SurfaceModel one;
        one.points = {X};
        on_p += in_contact(one, Eigen::Matrix4d::Identity(), p.surface, T_before[b], opt.contact_m);
      }
      if (2 * on_p >= c.X_base.size() && (on_p > most || h > hold)) cover = static_cast<int>(b), most = on_p, hold = h;
    }
  }
  if (cover >= 0) {
    // Standing still is judged against where the container stood when it first covered the
    // object (its track jitters by a few millimetres from frame to frame; one passing in front
    // moves centimetres).
    const Eigen::Matrix4d& T_cover = objects[static_cast<size_t>(cover)].T;
    if (o.container == cover && still(objects[static_cast<size_t>(cover)].surface, o.container_anchor, T_cover)) {
      ++o.contained_frames;
    } else {
      o.contained_frames = 1;
      o.container_anchor = T_cover;
    }
    o.container = cover;
    o.container_hold = hold;
    o.in_container = rigid_inverse(T_cover) * o.T;
  }
}

}  // namespace histpol::perception
