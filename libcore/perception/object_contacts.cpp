// Touching objects move together: an object is tried with the motion of a touching object that
// moved this frame (a Guess box lifted by its lid).
#include "libcore/perception/tracker_state.hpp"

namespace histpol::perception {
using detail::damped;
using detail::depth_at;
using detail::ObjectState;

// Objects in contact move together: a box lifted by its lid, whose own texture Lucas-Kanade
// cannot follow (stripes along the motion) while the hand covers its top. Each object is tried
// with the motion of each touching object that moved this frame; the motion is taken when,
// refined by ICP, it explains the depth clearly better than the object's own fit.
void OnlineTracker::State::follow_contacts(const std::vector<Eigen::Matrix4d>& T_before, const TrackerFrame& f) {
  for (size_t a = 0; a < objects.size(); ++a) {
    ObjectState& o = objects[a];
    if (o.surface.points.empty()) continue;
    // An object hidden inside a container keeps its pose in the container (containment.cpp):
    // touching the container's walls, it would otherwise be re-placed by their motion.
    if (contained(o)) {
      follow_occluding_object(o, T_before, f);
      continue;
    }
    const int own = depth_support(o, o.T);
    int best_score = own + std::max<int>(opt.depth_min_support, static_cast<int>(o.surface.points.size()) / 5);
    Eigen::Matrix4d best_T, best_motion;
    bool found = false;
    for (size_t b = 0; b < objects.size(); ++b) {
      const ObjectState& p = objects[b];
      if (b == a || p.lost_frames > 0 || !moving_prediction(T_before[b], p.T)) continue;
      if (!in_contact(o.surface, T_before[a], p.surface, T_before[b], opt.contact_m)) continue;
      const Eigen::Matrix4d motion = p.T * rigid_inverse(T_before[b]);
      const Eigen::Matrix4d T = align_to_depth(o.surface, motion * T_before[a], *view, {}, {}, icp_options()).T;
      const DepthScore d = score_pose(o.surface, T, *view, opt.inlier_m);
      if (d.support - d.through > best_score && d.support >= opt.depth_min_support && 4 * d.through <= d.support)
        best_score = d.support - d.through, best_T = T, best_motion = motion, found = true;
    }
    if (found) place(o, best_T, damped(best_motion, opt.velocity_damping), f), o.contact_step = true;
    else if (o.lost_frames > 0) follow_occluding_object(o, T_before, f);
    else o.container = -1, o.contained_frames = 0;
  }
}

}  // namespace histpol::perception
