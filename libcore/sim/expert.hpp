// The scripted expert: a stand-in for haptic teleoperation (RH20T-style). It walks the task's
// program, compiles each skill into minimum-jerk segments between waypoints, varies its speed
// per episode, adds small pose noise and short pauses, and emits 10 Hz TCP commands. After each
// pick's closing it checks its fingers, and takes an object that slipped out
// (World::slip_probability) again where it lies. By default it always takes the correct option;
// `random_decisions` picks options uniformly instead.
#pragma once

#include <deque>
#include <string>
#include <vector>

#include "libcore/sim/task.hpp"
#include "libcore/sim/world.hpp"

namespace histpol::sim {

struct ExpertOptions {
  bool random_decisions = false;
  double control_hz = 10.0;
  double speed_min = 0.8, speed_max = 1.25;  // per-episode speed factor range
  double nominal_speed_mps = 0.20;           // mean speed of a segment at factor 1
  double nominal_angular_rps = 1.3;
  double position_noise_m = 0.0015;          // per waypoint, Gaussian sigma
  double yaw_noise_rad = 0.015;
  double tremor_m = 0.0008;                  // slow hand drift while moving (Ornstein-Uhlenbeck
  double tremor_time_s = 0.5;                //   sigma and time constant), like a haptic device
  double pause_probability = 0.25;           // after each skill
  double max_pause_s = 0.6;
  // A handle (the shovel's) is taken up to this far from its middle, uniformly, as a teleoperator
  // takes a bar wherever the hand lands; the later skills carry the object where it was taken.
  // 0: always the middle. Demonstrations with spread show a policy how to carry an off-centre
  // grasp (docs/sim.md, "Expert").
  double handle_grasp_spread_m = 0.0;
  // A pick's approach point, above the object, is put up to this far beside it (horizontally,
  // uniform over the disc), and the descent corrects the offset on the way down: the corrective
  // motion a teleoperator makes after a rough approach, which a learned policy whose reach is a
  // few centimetres off would need to have seen to recover (DART-style noise injection, Laskey
  // et al. 2017; its effect here: docs/results.md). 0: straight down from above the grasp point,
  // no draw.
  double approach_offset_m = 0.0;
  // With this probability a pick first closes beside the object, 30-45 mm off in a random
  // direction (outside the grasp box whichever way), lifts 4 cm holding nothing, opens, moves
  // over and takes the object as usual: the recovery from a missed grasp that a learned policy
  // needs and perfect demonstrations never show (docs/sim.md, "Missed grasps"). On swap_hard
  // at 0.3 HistACT learned the retry, but also to open after grasps that held, and its first
  // reach widened (docs/results.md). 0: no draw, demos stay as they were.
  double regrasp_probability = 0.0;
};

class Expert {
 public:
  Expert(Task& task, uint64_t seed, ExpertOptions options = {});

  // The next command given the current world. After the program ends it keeps returning the
  // last pose with stop = true.
  Action act(const World& world);
  bool finished() const { return finished_; }
  // Labels of the options it took, in order (for decision-point labels in recordings).
  const std::vector<std::string>& choices() const { return choices_; }
  double speed_factor() const { return speed_; }

 private:
  struct Segment {
    Pose from, to;
    double width_from = 0, width_to = 0;
    int steps = 1;
    int done = 0;
  };

  void next_skill(const World& world);
  void compile(const Skill& skill, const World& world);
  void move_to(const Pose& target, double width, double min_s = 0.6, bool noisy = true);
  void set_width(double width, double seconds);
  void wait(double seconds);
  Pose noisy(const Pose& p);
  double draw_pause();  // seconds of the operator's pause after a skill, 0 for none

  Task& task_;
  Rng rng_;
  ExpertOptions opts_;
  double speed_ = 1.0;
  int phase_ = 0;
  bool finished_ = false;
  bool stopping_ = false;
  std::deque<Skill> skills_;
  std::deque<Segment> segments_;
  Pose cmd_pose_;
  double cmd_width_ = 0.08;
  bool started_ = false;
  std::vector<std::string> choices_;
  Vec3 tremor_ = Vec3::Zero();
  // The closing pick's lift and pause, run by ConfirmGrasp when the fingers hold the object.
  Pose pending_lift_;
  double pending_pause_s_ = 0;
  // Picks of one object that came up empty in a row; after kMaxRetries it lifts anyway (and the
  // task judges the empty-handed carry).
  int retries_ = 0;
  static constexpr int kMaxRetries = 3;
};

}  // namespace histpol::sim
