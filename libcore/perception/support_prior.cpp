// The support prior: objects that started on the table rest on it unless something carries them
// (base-frame -z is down).
#include "libcore/perception/tracker_state.hpp"

namespace histpol::perception {
using detail::damped;
using detail::depth_at;
using detail::ObjectState;
namespace {
constexpr double kMaxSink_m = 0.015;  // as the motion fit's no-sink check (point_tracker.cpp)
}  // namespace

// An object that started on the table and is neither held nor carried settles back onto it
// when it floats above its resting height: a box set down by the hand slides vertically along
// its own front face unseen (vertical stripes for Lucas-Kanade, a plane for the depth), and an
// object dropped into a box falls out of view. The lowered pose must explain the depth as
// well as the current one, so a visibly lifted object stays where it is seen.
void OnlineTracker::State::settle(ObjectState& o) {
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
  double z_min = 1e9;
  for (const Eigen::Vector3d& m : o.surface.points) z_min = std::min(z_min, geometry::transform_point(o.T, m).z());
  const double dz = z_min - o.rest_z;
  if (dz < 0.003 || dz > opt.max_fall_m) return;
  Eigen::Matrix4d lowered = o.T;
  lowered(2, 3) -= dz;
  if (!released && depth_support(o, lowered) + 2 < depth_support(o, o.T)) return;
  o.T = lowered;
  o.velocity(2, 3) = 0;
}

}  // namespace histpol::perception
