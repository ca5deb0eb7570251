// How a trial ends: at rest (the robot's own stop, judged by the task) or by the clock (the
// pending decision is left unreached). docs/metrics.md, "Decision points".
#include <gtest/gtest.h>

#include <cmath>

#include "libcore/sim/env.hpp"
#include "tests/libcore/sim/sim_steps.hpp"

namespace histpol::sim {
namespace {

SimOptions short_trials(const std::string& task) {
  SimOptions o;
  o.task = task;
  o.idle_stop_s = 2.0;      // 20 steps at 10 Hz
  o.max_episode_s = 12.0;   // 120 steps
  return o;
}

// Steps `env` with `tcp_at(step)` and a fixed width until the trial ends; returns the steps taken.
template <typename TcpAt>
int run_until_done(SimEnv& env, TcpAt tcp_at, double width) {
  int steps = 0;
  while (!env.done()) {
    Action a;
    a.tcp = tcp_at(steps);
    a.gripper_width_m = width;
    env.step(a);
    ++steps;
  }
  return steps;
}

TEST(TrialEnd, AJitterInPlaceComesToRestAndIsJudgedAsAStop) {
  SimEnv env(short_trials("add_salt"));
  env.reset(0);
  const Pose home = env.world().robot.tcp;
  const double width = env.world().robot.width_m;
  // Each new chunk starts 2 mm from where the last one led (a 4-step sawtooth along x), and the
  // whole creeps on at 0.3 mm per step, as the add_salt policies do at home.
  const int steps = run_until_done(
      env,
      [&](int k) { return make_pose(home.translation() + Vec3(0.0005 * (k % 4) + 0.0003 * k, 0, 0), Mat3(home.linear())); },
      width);
  EXPECT_EQ(steps, 20);  // 2 s at rest, well before the 12 s limit
  const TrialResult r = env.result();
  EXPECT_FALSE(r.timed_out);
  ASSERT_EQ(r.decisions.size(), 1u);  // "remain idle" at D1 is the robot's choice: wrong
  EXPECT_EQ(r.decisions[0].choice, "stop");
  EXPECT_FALSE(r.decisions[0].correct);
}

TEST(TrialEnd, ASlowReachIsNotRest) {
  SimEnv env(short_trials("add_salt"));
  env.reset(0);
  const Pose home = env.world().robot.tcp;
  // 3 mm per step (3 cm/s, a slow reach): 2 cm from where it began after seven steps, 36 cm in all.
  const int steps = run_until_done(
      env, [&](int k) { return make_pose(home.translation() + Vec3(0, 0.003 * k, 0), Mat3(home.linear())); },
      env.world().robot.width_m);
  EXPECT_EQ(steps, 120);
  EXPECT_TRUE(env.result().timed_out);
}

TEST(TrialEnd, TheClockLeavesThePendingDecisionUnreached) {
  SimEnv env(short_trials("guess_hard"));
  env.reset(3);
  while (env.in_preload()) env.step_preload();
  const Pose home = env.world().robot.tcp;
  // Keeps acting (a 3 cm circle, the gripper opening and closing in the air) until the limit.
  int k = 0;
  while (!env.done()) {
    const double a = 0.3 * k;
    Action act;
    act.tcp = make_pose(home.translation() + 0.03 * Vec3(std::cos(a), std::sin(a), 0), Mat3(home.linear()));
    act.gripper_width_m = k % 10 < 5 ? 0.08 : 0.0;
    env.step(act);
    ++k;
  }
  const TrialResult r = env.result();
  EXPECT_TRUE(r.timed_out);
  EXPECT_TRUE(r.decisions.empty());  // D1 was never reached: not a wrong "stop"
  EXPECT_FALSE(r.success);
  const Metrics m = compute_metrics({r});
  EXPECT_EQ(m.decisions_made, 0);
  EXPECT_DOUBLE_EQ(m.al, 0.0);
  EXPECT_DOUBLE_EQ(m.sr, 0.0);
}

TEST(TrialEnd, TheExpertStillEndsByItsOwnStop) {
  SimOptions o = short_trials("three_scoop");
  o.max_episode_s = 150;
  SimEnv env(o);
  const TrialResult r = testing::run_expert(env, 2);
  EXPECT_FALSE(r.timed_out);
  EXPECT_TRUE(r.success);
}

}  // namespace
}  // namespace histpol::sim
