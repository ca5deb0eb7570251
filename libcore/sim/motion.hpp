// Minimum-jerk interpolation between poses (Flash & Hogan), used by the expert and the hand.
#pragma once

#include "libcore/sim/types.hpp"

namespace histpol::sim {

// s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5: zero velocity and acceleration at both ends.
inline double min_jerk(double tau) {
  tau = std::clamp(tau, 0.0, 1.0);
  return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
}

// Linear in position, slerp in rotation, at phase s in [0, 1].
inline Pose interpolate(const Pose& a, const Pose& b, double s) {
  const Eigen::Quaterniond qa(a.rotation()), qb(b.rotation());
  return make_pose(a.translation() + s * (b.translation() - a.translation()),
                   qa.slerp(s, qb).normalized().toRotationMatrix());
}

inline double rotation_angle(const Pose& a, const Pose& b) {
  return Eigen::Quaterniond(a.rotation()).angularDistance(Eigen::Quaterniond(b.rotation()));
}

}  // namespace histpol::sim
