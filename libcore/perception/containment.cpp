// Containment: a lost object hidden inside another one (the toy in its closed box) rides with it.
#include "libcore/perception/tracker_state.hpp"

namespace histpol::perception {
using detail::damped;
using detail::depth_at;
using detail::ObjectState;

// Its container is the object whose surface covered most of it while both stood still for a few
// frames (it is kept until the object is seen again); an object merely passing in front (a lid
// the hand carries over a box) is moving all the while and never becomes one. It stays lost (its
// points invisible) until it is seen again.
void OnlineTracker::State::follow_occluding_object(ObjectState& o, const std::vector<Eigen::Matrix4d>& T_before) {
  const std::vector<Eigen::Vector3d>& covering = o.occluder.X_base;
  int cover = -1;
  const DepthScore d = score_pose(o.surface, o.T, *view, opt.inlier_m);
  const int occluded = d.in_view - d.support - d.through;
  // Covered where it is: not partly seen (still there), not seen through (already gone).
  if (covering.size() >= 4 && d.in_view > 0 && d.support <= std::max(2, d.in_view / 10) && 5 * occluded >= 4 * d.in_view)
    for (size_t b = 0; b < objects.size() && cover < 0; ++b) {
      const ObjectState& p = objects[b];
      if (&p == &o || p.lost_frames > 0) continue;
      size_t on_p = 0;
      for (const Eigen::Vector3d& X : covering) {
        SurfaceModel one;
        one.points = {X};
        on_p += in_contact(one, Eigen::Matrix4d::Identity(), p.surface, T_before[b], opt.contact_m);
      }
      if (2 * on_p >= covering.size()) cover = static_cast<int>(b);
    }
  if (cover >= 0 && !moving_prediction(T_before[static_cast<size_t>(cover)], objects[static_cast<size_t>(cover)].T)) {
    o.contained_frames = o.container == cover ? o.contained_frames + 1 : 1;
    o.container = cover;
    o.in_container = rigid_inverse(objects[static_cast<size_t>(cover)].T) * o.T;
    return;
  }
  // Once established, the object keeps its pose relative to the container, whatever covers it
  // this frame (the hand that lifts the box covers the object inside too) and however the
  // container's own track moves (held, carried, lost and found again).
  if (!contained(o)) return;
  const Eigen::Matrix4d T = objects[static_cast<size_t>(o.container)].T * o.in_container;
  if (moving_prediction(o.T, T)) o.T = T, o.contact_step = true;
}

}  // namespace histpol::perception
