// The support prior: objects that started on the table rest on it unless something carries them
// (base-frame -z is down).
#include "libcore/perception/tracker_state.hpp"

#include <cmath>

namespace histpol::perception {
using detail::damped;
using detail::depth_at;
using detail::ObjectState;
namespace {
constexpr double kMaxSink_m = 0.015;  // as the motion fit's no-sink check (point_tracker.cpp)
constexpr double kMinTilt_rad = 0.03;  // smaller tilts are the fit's jitter
constexpr int kUprightAfterFrames = 3;  // set down: it stood still this long (the hand tilts a box as it lifts it)
}  // namespace

// An object that started on the table and is neither held nor carried settles back onto it
// when it floats above its resting height: a box set down by the hand slides vertically along
// its own front face unseen (vertical stripes for Lucas-Kanade, a plane for the depth), and an
// object dropped into a box falls out of view. The lowered pose must explain the depth as
// well as the current one, so a visibly lifted object stays where it is seen.
void OnlineTracker::State::settle(ObjectState& o, const TrackerFrame& f) {
  if (!opt.support_prior || !o.on_table || o.attached || o.surface.points.empty()) return;
  // Nothing sinks into the table, whatever moved it (the hand's motion, a touching object's): a
  // box the hand carries and sets down would otherwise end below the table, out of contact with
  // its own lid. (Not for an object in the gripper, whose surface model a rotation can lower.)
  if (const double sunk = o.rest_z - detail::lowest_z(o, o.T); sunk > kMaxSink_m) {
    o.T(2, 3) += sunk;
    o.velocity(2, 3) = std::max(0.0, o.velocity(2, 3));
  }
  if (o.hand_carried || o.contact_step) return;
  // Let go of by the hand and lost at once: it fell, whatever the hand's surface at its last
  // pose shows (the hand, not the gripper, had it).
  const bool released = o.hand_carried_before && !o.hand_carried && o.lost_frames > 0;
  if (released) o.since_release = 0;
  // Within the reach of a gripper that is acting (it moved in the last second) the object may be
  // held before its motion shows it. A parked robot holds nothing: a box the hand sets down
  // beside it would otherwise keep the height it was carried at.
  if (!released && prev_tcp_valid && since_tcp_moved <= opt.gripper_active_frames &&
      (geometry::transform_point(o.T, o.surface.centroid) - prev_tcp.topRightCorner<3, 1>()).norm() < opt.gripper_reach_m)
    return;
  // It stands on its base, as it did at the start: a tilt about the camera's viewing direction
  // turns a box's front face within its own plane, which the depth does not see (a box set down
  // after the shuffle kept a 17-25 degree roll, its far end 2 cm up). Once it has stood still for
  // a few frames (the hand tilts a box as it lifts it), the tilt is removed about the surface
  // centroid when the upright pose explains the depth about as well.
  Eigen::Matrix4d rest = o.T, velocity = o.velocity;
  if (opt.upright_prior && o.still_frames >= kUprightAfterFrames) {
    const Eigen::Matrix3d R = o.T.topLeftCorner<3, 3>();
    const double yaw = std::atan2(R(1, 0) - R(0, 1), R(0, 0) + R(1, 1));
    const Eigen::Matrix3d R_up = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    if (Eigen::AngleAxisd(Eigen::Matrix3d(R * R_up.transpose())).angle() > kMinTilt_rad) {
      Eigen::Matrix4d upright = o.T;
      upright.topLeftCorner<3, 3>() = R_up;
      upright.topRightCorner<3, 1>() = geometry::transform_point(o.T, o.surface.centroid) - R_up * o.surface.centroid;
      const int margin = std::max<int>(2, static_cast<int>(o.surface.points.size()) / 10);
      if (released || depth_support(o, upright) + margin >= depth_support(o, o.T)) rest = upright, velocity = Eigen::Matrix4d::Identity();
    }
  }
  const double dz = detail::lowest_z(o, rest) - o.rest_z;
  if (dz >= 0.003 && dz <= opt.max_fall_m) {
    Eigen::Matrix4d lowered = rest;
    lowered(2, 3) -= dz;
    if (released || depth_support(o, lowered) + 2 >= depth_support(o, rest)) rest = lowered, velocity(2, 3) = 0;
  }
  if (rest == o.T) return;
  // A tracked object's points are re-seeded on the settled pose: those Lucas-Kanade follows slid
  // along the box's stripes as it was carried, and would fit the old pose again in the next frame.
  if (opt.settle_reseeds && o.lost_frames == 0) {
    place(o, rest, velocity, f);
  } else {
    o.T = rest;
    o.velocity = velocity;
  }
}

// An object that started resting on another (a lid on its box) sits on it the same way when it
// is back near it: a thin lid agrees with the depth on any plane within the fit's tolerance, and
// its track slid off its box's top or down onto the box's front face, centimetres from where it
// sits. When both have stood still for a few frames and the lid's track lies within the search
// reach of its seat, the seat is taken if the depth supports it as a depth-only fit and explains
// the depth about as well as the current pose (a lid set aside beside its box leaves the box open,
// and the camera sees into it through the seat).
void OnlineTracker::State::seat(ObjectState& o, const TrackerFrame& f) {
  if (!opt.seat_on_base || o.base < 0 || o.attached || o.hand_carried || contained(o) || o.still_frames < kUprightAfterFrames) return;
  const ObjectState& b = objects[static_cast<size_t>(o.base)];
  if (b.lost_frames > 0 || b.attached || b.hand_carried || b.still_frames < kUprightAfterFrames) return;
  const Eigen::Matrix4d& seated = b.T;  // both rested so at the start, where every motion is the identity
  const Eigen::Vector3d off = geometry::transform_point(seated, o.surface.centroid) - geometry::transform_point(o.T, o.surface.centroid);
  // Within reach of its seat, and off it by more than holding still would move it (3 mm or
  // 0.03 rad of its pose: a lid whose track slides millimetres on its box is re-seeded too).
  if (off.head<2>().norm() > opt.depth_search_m || std::abs(off.z()) > 0.08 || !moving_prediction(o.T, seated)) return;
  const DepthScore d = score_pose(o.surface, seated, *view, opt.inlier_m);
  if (d.support < std::max(opt.depth_min_support, static_cast<int>(opt.depth_min_fraction * d.in_view)) || 4 * d.through > d.support) return;
  const int margin = std::max<int>(2, static_cast<int>(o.surface.points.size()) / 10);
  if (d.support - d.through + margin < depth_support(o, o.T)) return;
  place(o, seated, Eigen::Matrix4d::Identity(), f);
}

}  // namespace histpol::perception
