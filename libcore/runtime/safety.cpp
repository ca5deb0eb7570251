// Workspace clip, per-step limits, NaN guard and watchdog hold.
#include "libcore/runtime/safety.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace histpol::runtime {

namespace {

Eigen::Vector3d vec_from_json(const nlohmann::json& j) { return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()}; }
nlohmann::json vec_to_json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

bool finite(const Command& c) {
  return c.position_m.allFinite() && c.rotation.allFinite() && std::isfinite(c.gripper_width_m);
}

// A rotation matrix near orthonormal with det +1 (rotation_from_6d of degenerate input is not).
bool proper_rotation(const Eigen::Matrix3d& R) {
  return (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 && R.determinant() > 0;
}

}  // namespace

nlohmann::json SafetyOptions::to_json() const {
  return {{"workspace_min", vec_to_json(workspace_min)}, {"workspace_max", vec_to_json(workspace_max)},
          {"max_step_m", max_step_m}, {"max_step_rad", max_step_rad}, {"max_gripper_step_m", max_gripper_step_m},
          {"min_gripper_m", min_gripper_m}, {"max_gripper_m", max_gripper_m}, {"watchdog_timeout_s", watchdog_timeout_s}};
}

SafetyOptions SafetyOptions::from_json(const nlohmann::json& j) {
  SafetyOptions o;
  if (j.contains("workspace_min")) o.workspace_min = vec_from_json(j.at("workspace_min"));
  if (j.contains("workspace_max")) o.workspace_max = vec_from_json(j.at("workspace_max"));
  o.max_step_m = j.value("max_step_m", o.max_step_m);
  o.max_step_rad = j.value("max_step_rad", o.max_step_rad);
  o.max_gripper_step_m = j.value("max_gripper_step_m", o.max_gripper_step_m);
  o.min_gripper_m = j.value("min_gripper_m", o.min_gripper_m);
  o.max_gripper_m = j.value("max_gripper_m", o.max_gripper_m);
  o.watchdog_timeout_s = j.value("watchdog_timeout_s", o.watchdog_timeout_s);
  return o;
}

SafetyCounters& SafetyCounters::operator+=(const SafetyCounters& o) {
  steps += o.steps;
  workspace_clips += o.workspace_clips;
  translation_limits += o.translation_limits;
  rotation_limits += o.rotation_limits;
  gripper_limits += o.gripper_limits;
  nan_holds += o.nan_holds;
  watchdog_holds += o.watchdog_holds;
  return *this;
}

nlohmann::json SafetyCounters::to_json() const {
  return {{"steps", steps}, {"workspace_clips", workspace_clips}, {"translation_limits", translation_limits},
          {"rotation_limits", rotation_limits}, {"gripper_limits", gripper_limits}, {"nan_holds", nan_holds},
          {"watchdog_holds", watchdog_holds}};
}

SafetyCounters SafetyCounters::from_json(const nlohmann::json& j) {
  SafetyCounters c;
  c.steps = j.value("steps", int64_t{0});
  c.workspace_clips = j.value("workspace_clips", int64_t{0});
  c.translation_limits = j.value("translation_limits", int64_t{0});
  c.rotation_limits = j.value("rotation_limits", int64_t{0});
  c.gripper_limits = j.value("gripper_limits", int64_t{0});
  c.nan_holds = j.value("nan_holds", int64_t{0});
  c.watchdog_holds = j.value("watchdog_holds", int64_t{0});
  return c;
}

double rotation_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const double c = ((a.transpose() * b).trace() - 1) / 2;
  return std::acos(std::clamp(c, -1.0, 1.0));
}

void SafetyFilter::reset(const Command& measured) {
  last_ = measured;
  last_.position_m = measured.position_m.cwiseMax(options_.workspace_min).cwiseMin(options_.workspace_max);
  last_.gripper_width_m = std::clamp(measured.gripper_width_m, options_.min_gripper_m, options_.max_gripper_m);
  started_ = true;
}

Command SafetyFilter::apply(const Command& proposed) {
  ++counters_.steps;
  if (!started_) reset(proposed);
  if (!finite(proposed) || !proper_rotation(proposed.rotation)) {
    ++counters_.nan_holds;
    return last_;
  }
  Command out = proposed;
  // Workspace box first, then the step limits from the last command (which is inside the box,
  // so the limited step stays inside too: the box is convex).
  const Eigen::Vector3d boxed = out.position_m.cwiseMax(options_.workspace_min).cwiseMin(options_.workspace_max);
  if ((boxed - out.position_m).norm() > 0) ++counters_.workspace_clips;
  out.position_m = boxed;
  const Eigen::Vector3d step = out.position_m - last_.position_m;
  if (step.norm() > options_.max_step_m) {
    out.position_m = last_.position_m + step * (options_.max_step_m / step.norm());
    ++counters_.translation_limits;
  }
  const double angle = rotation_angle(last_.rotation, out.rotation);
  if (angle > options_.max_step_rad) {
    const Eigen::Quaterniond q0(last_.rotation), q1(out.rotation);
    out.rotation = q0.slerp(options_.max_step_rad / angle, q1).normalized().toRotationMatrix();
    ++counters_.rotation_limits;
  }
  double width = std::clamp(out.gripper_width_m, options_.min_gripper_m, options_.max_gripper_m);
  const double dw = width - last_.gripper_width_m;
  if (std::abs(dw) > options_.max_gripper_step_m) {
    width = last_.gripper_width_m + std::copysign(options_.max_gripper_step_m, dw);
    ++counters_.gripper_limits;
  }
  out.gripper_width_m = width;
  last_ = out;
  return out;
}

Command SafetyFilter::hold() {
  ++counters_.steps;
  ++counters_.watchdog_holds;
  return last_;
}

}  // namespace histpol::runtime
