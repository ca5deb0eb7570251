// The deploy runtime's last line of defence between a policy and the arm: a workspace box,
// per-step limits on translation, rotation and gripper travel, NaN/Inf guards and an observation
// watchdog (deployment.md Sec. 3 and 8.5: RISE's safe-workspace clip, LeRobot's
// max_relative_target, ur_rtde's watchdog). Every intervention is counted.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>

namespace histpol::runtime {

// Defaults: RISE's safe workspace [0.2, -0.4, 0] - [0.8, 0.4, 0.4] m less its 2 mm SAFE_EPS, which
// in this simulator's base frame (the same axes: x forward, y left, z up from the table top) lies
// inside the sim's own TCP clip x [0.15, 0.85], y [-0.45, 0.45], z [0.004, 0.50]; its floor is
// raised to 5 mm above the table. The expert's commands on all seven tasks (20 seeds each) stay in
// x [0.30, 0.72], y [-0.30, 0.30], z [0.012, 0.28], with steps of at most 0.048 m, 0.29 rad and
// 0.023 m of finger travel at 10 Hz. The per-step limits sit just above those and above the sim's
// velocity caps (0.40 m/s, 3.0 rad/s, 0.25 m/s of fingers), so a sane policy is never limited
// while a wild one cannot jump. The bundle stores its own box (the demonstrations' range + margin).
struct SafetyOptions {
  Eigen::Vector3d workspace_min{0.202, -0.398, 0.005};  // base frame, metres
  Eigen::Vector3d workspace_max{0.798, 0.398, 0.398};
  double max_step_m = 0.05;          // translation per control step
  double max_step_rad = 0.35;        // rotation per control step
  double max_gripper_step_m = 0.03;  // finger gap change per control step
  double min_gripper_m = 0.0, max_gripper_m = 0.095;  // Dahuan AG-95
  double watchdog_timeout_s = 0.5;   // hold the arm when no observation arrived for this long

  nlohmann::json to_json() const;
  static SafetyOptions from_json(const nlohmann::json& j);  // missing keys keep their defaults
};

// What the arm is told to do: TCP pose in the base frame and the finger gap.
struct Command {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  double gripper_width_m = 0;
};

struct SafetyCounters {
  int64_t steps = 0;             // commands filtered
  int64_t workspace_clips = 0;   // steps whose position was moved into the box
  int64_t translation_limits = 0, rotation_limits = 0, gripper_limits = 0;
  int64_t nan_holds = 0;         // non-finite commands replaced by the last safe one
  int64_t watchdog_holds = 0;    // steps held because observations stopped
  SafetyCounters& operator+=(const SafetyCounters& o);
  nlohmann::json to_json() const;
  static SafetyCounters from_json(const nlohmann::json& j);
};

// Filters a stream of commands. reset() with the measured state before the first command;
// after that every output is within the limits of the previous output (the last commanded pose,
// which a streaming controller interpolates from) and inside the workspace box.
class SafetyFilter {
 public:
  explicit SafetyFilter(SafetyOptions options = {}) : options_(options) {}
  void reset(const Command& measured);
  Command apply(const Command& proposed);
  // The watchdog's hold: the last commanded pose again, the gripper unchanged.
  Command hold();
  const Command& last() const { return last_; }
  const SafetyCounters& counters() const { return counters_; }
  const SafetyOptions& options() const { return options_; }

 private:
  SafetyOptions options_;
  Command last_;
  bool started_ = false;
  SafetyCounters counters_;
};

// Holds when observations stop: feed() with each observation's arrival time (virtual or wall).
class Watchdog {
 public:
  explicit Watchdog(double timeout_s) : timeout_s_(timeout_s) {}
  void feed(double now_s) { last_s_ = now_s, fed_ = true; }
  // True once `now_s` is more than the timeout past the last observation (or none ever came).
  bool expired(double now_s) const { return !fed_ || now_s - last_s_ > timeout_s_ + 1e-9; }
  void reset() { fed_ = false; }

 private:
  double timeout_s_;
  double last_s_ = 0;
  bool fed_ = false;
};

// The rotation angle between two rotation matrices (radians, in [0, pi]).
double rotation_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

}  // namespace histpol::runtime
