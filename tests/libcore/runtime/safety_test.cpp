// The safety filter and watchdog under adversarial commands: NaN, Inf, huge jumps, positions
// outside the workspace, degenerate rotations and gripper flips.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>

#include "libcore/runtime/safety.hpp"

namespace histpol::runtime {
namespace {

Command ready() {
  Command c;
  c.position_m = {0.5, 0, 0.17};
  c.rotation = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()).toRotationMatrix();  // tool down
  c.gripper_width_m = 0.08;
  return c;
}

Eigen::Matrix3d random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return q.normalized().toRotationMatrix();
}

// Every output obeys every limit relative to the previous output.
void expect_within_limits(const SafetyOptions& o, const Command& prev, const Command& out, int step) {
  SCOPED_TRACE("step " + std::to_string(step));
  ASSERT_TRUE(out.position_m.allFinite() && out.rotation.allFinite() && std::isfinite(out.gripper_width_m));
  for (int i = 0; i < 3; ++i) {
    EXPECT_GE(out.position_m[i], o.workspace_min[i] - 1e-12);
    EXPECT_LE(out.position_m[i], o.workspace_max[i] + 1e-12);
  }
  EXPECT_LE((out.position_m - prev.position_m).norm(), o.max_step_m + 1e-9);
  EXPECT_LE(rotation_angle(prev.rotation, out.rotation), o.max_step_rad + 1e-6);
  EXPECT_NEAR((out.rotation * out.rotation.transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-9);
  EXPECT_GT(out.rotation.determinant(), 0);
  EXPECT_LE(std::abs(out.gripper_width_m - prev.gripper_width_m), o.max_gripper_step_m + 1e-12);
  EXPECT_GE(out.gripper_width_m, o.min_gripper_m);
  EXPECT_LE(out.gripper_width_m, o.max_gripper_m);
}

TEST(Safety, LimitsHoldOnEveryStepUnderAdversarialCommands) {
  const SafetyOptions o;
  SafetyFilter f(o);
  f.reset(ready());
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  Command prev = f.last();
  int expected_nan = 0;
  for (int step = 0; step < 2000; ++step) {
    Command c = prev;
    switch (step % 8) {
      case 0: c.position_m[step % 3] = nan, ++expected_nan; break;                       // NaN position
      case 1: c.gripper_width_m = (step / 8) % 2 ? inf : -inf, ++expected_nan; break;    // Inf gripper
      case 2: c.position_m += Eigen::Vector3d(u(rng), u(rng), u(rng)) * 10; break;       // huge jump
      case 3: c.position_m = {5.0, -3.0, -1.0}; break;                                   // far outside the box
      case 4: c.rotation = random_rotation(rng); break;                                  // rotation jump
      case 5: c.gripper_width_m = (step / 8) % 2 ? 0.0 : 0.095; break;                   // gripper flip
      case 6: c.rotation = Eigen::Matrix3d::Zero(), ++expected_nan; break;               // degenerate 6D decode
      case 7: c.rotation(0, 0) = inf, c.position_m.x() = nan, ++expected_nan; break;
    }
    const Command out = f.apply(c);
    expect_within_limits(o, prev, out, step);
    prev = out;
  }
  const SafetyCounters& n = f.counters();
  EXPECT_EQ(n.steps, 2000);
  EXPECT_EQ(n.nan_holds, expected_nan);
  EXPECT_GT(n.workspace_clips, 250);     // every case 3, and the big jumps that leave the box
  EXPECT_GT(n.translation_limits, 250);  // cases 2 and 3
  EXPECT_GT(n.rotation_limits, 200);     // most random rotations are more than 0.35 rad away
  EXPECT_GT(n.gripper_limits, 100);      // every other flip of 9.5 cm (the others step 3 cm)
  EXPECT_EQ(n.watchdog_holds, 0);
}

TEST(Safety, NonFiniteCommandHoldsTheLastSafeOneExactly) {
  SafetyFilter f;
  f.reset(ready());
  Command good = ready();
  good.position_m.x() += 0.01;
  const Command safe = f.apply(good);
  Command bad = good;
  bad.position_m.y() = std::numeric_limits<double>::quiet_NaN();
  const Command held = f.apply(bad);
  EXPECT_EQ(held.position_m, safe.position_m);
  EXPECT_EQ(held.rotation, safe.rotation);
  EXPECT_EQ(held.gripper_width_m, safe.gripper_width_m);
  EXPECT_EQ(f.counters().nan_holds, 1);
}

TEST(Safety, SaneCommandsPassUnchanged) {
  SafetyFilter f;
  f.reset(ready());
  Command c = ready();
  for (int i = 0; i < 50; ++i) {
    c.position_m += Eigen::Vector3d(0.004, -0.003, 0.001);
    c.rotation = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitZ()).toRotationMatrix() * c.rotation;
    c.gripper_width_m = 0.08 - 0.001 * i;
    const Command out = f.apply(c);
    EXPECT_EQ(out.position_m, c.position_m);
    EXPECT_EQ(out.rotation, c.rotation);
    EXPECT_EQ(out.gripper_width_m, c.gripper_width_m);
  }
  const SafetyCounters& n = f.counters();
  EXPECT_EQ(n.workspace_clips + n.translation_limits + n.rotation_limits + n.gripper_limits + n.nan_holds, 0);
}

TEST(Safety, LimitedStepsConvergeOnAFarTarget) {
  SafetyOptions o;
  SafetyFilter f(o);
  f.reset(ready());
  Command target = ready();
  target.position_m = {0.3, 0.3, 0.05};
  target.gripper_width_m = 0.0;
  Command out;
  for (int i = 0; i < 40; ++i) out = f.apply(target);
  EXPECT_NEAR((out.position_m - target.position_m).norm(), 0, 1e-12);  // 0.37 m at 5 cm a step: 8 steps
  EXPECT_EQ(out.gripper_width_m, 0.0);
  EXPECT_EQ(f.counters().translation_limits, 7);
  EXPECT_EQ(f.counters().gripper_limits, 2);  // 8 cm at 3 cm a step
}

TEST(Safety, OptionsRoundTripThroughJson) {
  SafetyOptions o;
  o.workspace_min = {0.1, -0.2, 0.01};
  o.max_step_rad = 0.1;
  o.watchdog_timeout_s = 2;
  const SafetyOptions back = SafetyOptions::from_json(o.to_json());
  EXPECT_EQ(back.to_json(), o.to_json());
  EXPECT_EQ(SafetyOptions::from_json(nlohmann::json::object()).to_json(), SafetyOptions().to_json());
}

TEST(Watchdog, ExpiresOnlyAfterTheTimeout) {
  Watchdog w(0.5);
  EXPECT_TRUE(w.expired(0.0));  // nothing observed yet
  w.feed(1.0);
  EXPECT_FALSE(w.expired(1.0));
  EXPECT_FALSE(w.expired(1.5));
  EXPECT_TRUE(w.expired(1.6));
  w.feed(1.6);
  EXPECT_FALSE(w.expired(1.7));
}

TEST(Safety, HoldRepeatsTheLastCommandAndCounts) {
  SafetyFilter f;
  f.reset(ready());
  Command c = ready();
  c.position_m.z() += 0.02;
  c.gripper_width_m = 0.06;
  const Command last = f.apply(c);
  for (int i = 0; i < 3; ++i) {
    const Command h = f.hold();
    EXPECT_EQ(h.position_m, last.position_m);
    EXPECT_EQ(h.rotation, last.rotation);
    EXPECT_EQ(h.gripper_width_m, last.gripper_width_m);
  }
  EXPECT_EQ(f.counters().watchdog_holds, 3);
  EXPECT_EQ(f.counters().steps, 4);
}

}  // namespace
}  // namespace histpol::runtime
