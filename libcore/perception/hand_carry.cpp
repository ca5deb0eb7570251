// Objects the human hand carries: the hand has no pose, so its motion is measured on the pixels
// that cover an object (occluder_motion.hpp) and becomes that object's motion prediction.
#include "libcore/perception/tracker_state.hpp"

namespace histpol::perception {
using detail::damped;
using detail::depth_at;
using detail::ObjectState;

// Each object's occluder translation since the last frame (one batched Lucas-Kanade call on
// the occluder pixels of all objects), where it could be estimated.
std::vector<std::optional<Eigen::Vector3d>> OnlineTracker::State::occluder_motions(const std::vector<cv::Mat>& cur) const {
  std::vector<std::optional<Eigen::Vector3d>> out(objects.size());
  if (opt.kind != TrackerKind::k3d || !opt.occluder_hypothesis) return out;
  std::vector<cv::Point2f> from, to;
  for (const ObjectState& o : objects) from.insert(from.end(), o.occluder.px.begin(), o.occluder.px.end());
  to = from;
  std::vector<uint8_t> ok;
  track_lk(cur, from, to, ok);
  size_t offset = 0;
  for (size_t k = 0; k < objects.size(); ++k) {
    const size_t n = objects[k].occluder.px.size();
    if (n > 0)
      out[k] = occluder_translation(objects[k].occluder, {to.begin() + static_cast<long>(offset), to.begin() + static_cast<long>(offset + n)},
                                    {ok.begin() + static_cast<long>(offset), ok.begin() + static_cast<long>(offset + n)}, *view,
                                    occluder_options());
    offset += n;
  }
  return out;
}
// The hand picks an object up: first it covers the object (its points are hidden, so
// Lucas-Kanade cannot follow), then the object leaves its place with the hand. The occluder's
// motion becomes the prediction when the depth sees through the object's last pose and
// explains the moved pose at least as well; it stays the prediction (carried) until the depth
// explains the object's own prediction clearly better (released) or nothing covers it.
void OnlineTracker::State::predict_with_occluder(ObjectState& o, const std::optional<Eigen::Vector3d>& hand, Eigen::Matrix4d& predicted) {
  o.hand_carried_before = o.hand_carried;
  o.since_release = std::min(o.since_release + 1, 1000);
  // An object inside a container moves with the container, not with the hand that covers both.
  if (!opt.occluder_hypothesis || o.attached || contained(o)) return;
  if (!hand) {
    o.hand_carried = false;
    return;
  }
  if (hand->norm() < 0.003) return;  // the hand holds still: nothing to tell
  Eigen::Matrix4d with_hand = o.T;
  with_hand.topRightCorner<3, 1>() += *hand;
  const int keep = depth_support(o, predicted), carried = depth_support(o, with_hand);
  const int margin = std::max<int>(3, static_cast<int>(o.surface.points.size()) / 10);
  if (o.hand_carried && keep > carried + margin) {
    o.hand_carried = false;
    return;
  }
  const int keep_through = score_pose(o.surface, predicted, *view, opt.departure_m).through;
  // An object the hand just let go of is not picked up again at once: its old pose "departs"
  // because it fell, and the hand's surface is still there to agree with a carried pose.
  if (o.hand_carried || (o.since_release > 10 && carried > keep && keep_through >= std::max(3, margin / 3))) {
    predicted = with_hand;
    o.hand_carried = o.hand_step = true;
  }
}

}  // namespace histpol::perception
