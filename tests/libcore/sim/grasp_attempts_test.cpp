// Grasp attempts: which closings of the empty gripper count, where the missed object was in the
// TCP frame, and their summary over trials.
#include <gtest/gtest.h>

#include <cmath>
#include <utility>

#include "tests/libcore/sim/sim_steps.hpp"

namespace histpol::sim {
namespace {

using testing::drive;
using testing::run_expert;

struct SaltScene {
  SimEnv env;
  int bottle = -1;
  Vec3 grasp_point = Vec3::Zero();
  explicit SaltScene(uint64_t seed, SimOptions options = testing::without_idle_stop("add_salt")) : env(std::move(options)) {
    env.reset(seed);
    bottle = env.world().find("salt_bottle");
    grasp_point = env.world().pose(bottle) * env.world().object(bottle).shape.grasp_local;
  }
};

TEST(GraspAttempts, TheExpertsGraspsAreRecordedOnTargetAndItsPreShapingIsNot) {
  SimOptions o;
  o.task = "add_salt";
  SimEnv env(o);
  const TrialResult r = run_expert(env, 3);
  ASSERT_TRUE(r.success);
  // The expert opens from 8 cm to the bottle's width plus a margin on the way (a closing that
  // stays wider than the bottle) and closes once, on it.
  ASSERT_EQ(r.grasp_attempts.size(), 1u);
  const GraspAttempt& a = r.grasp_attempts[0];
  EXPECT_TRUE(a.grasped);
  EXPECT_EQ(a.object_name, "salt_bottle");
  EXPECT_LT(a.offset_tcp_m.norm(), 0.002);
  EXPECT_EQ(a.frame, r.decisions.at(0).frame - 2);  // two frames of closing before the grasp decides D1
}

TEST(GraspAttempts, AClosingBesideTheBottleIsAMissWithItsOffsetInTheTcpFrame) {
  SaltScene s(0);
  // 3 cm beside the grasp point along TCP x (top-down yaw 0: base x and TCP x agree up to sign).
  const Pose above = make_pose(s.grasp_point + Vec3(0, 0, 0.1), top_down(0));
  const Pose beside = make_pose(s.grasp_point + above.linear().col(0) * 0.03, top_down(0));
  drive(s.env, above, 0.08, 40);
  drive(s.env, beside, 0.08, 40);
  drive(s.env, beside, 0.0, 15);
  drive(s.env, beside, 0.08, 15);
  // Then on it: a grasp.
  const Pose on = make_pose(s.grasp_point, top_down(0));
  drive(s.env, above, 0.08, 30);
  drive(s.env, on, 0.08, 40);
  drive(s.env, on, 0.0, 15);
  const TrialResult r = s.env.result();
  ASSERT_EQ(r.grasp_attempts.size(), 2u);
  const GraspAttempt& miss = r.grasp_attempts[0];
  EXPECT_FALSE(miss.grasped);
  EXPECT_EQ(miss.object, s.bottle);
  EXPECT_NEAR(miss.offset_tcp_m.x(), -0.03, 1e-3);  // the grasp point is 3 cm behind the TCP along its x
  EXPECT_NEAR(miss.offset_tcp_m.y(), 0.0, 1e-3);
  EXPECT_NEAR(miss.offset_tcp_m.z(), 0.0, 1e-3);
  EXPECT_FALSE(GraspBox::contains(miss.offset_tcp_m));
  // In base axes: from the TCP (3 cm along its x beside the grasp point) back to the grasp point.
  EXPECT_LT((miss.offset_base_m - (-0.03) * above.linear().col(0)).norm(), 1e-3);
  EXPECT_TRUE(r.grasp_attempts[1].grasped);
  EXPECT_LT(r.grasp_attempts[1].offset_tcp_m.norm(), 1e-3);
}

TEST(GraspAttempts, TheGraspAssistTakesAClosingBesideTheBottleCentresItAndKeepsTheRealOffset) {
  // The closing of the test above, 3 cm beside the bottle along TCP x: 1 cm outside GraspBox.
  auto close_beside = [](SaltScene& s, double beside_m) {
    const Pose above = make_pose(s.grasp_point + Vec3(0, 0, 0.1), top_down(0));
    const Pose beside = make_pose(s.grasp_point + above.linear().col(0) * beside_m, top_down(0));
    drive(s.env, above, 0.08, 40);
    drive(s.env, beside, 0.08, 40);
    drive(s.env, beside, 0.0, 15);
    return beside;
  };
  for (const double assist_m : {0.005, 0.015}) {
    SimOptions o = testing::without_idle_stop("add_salt");
    o.grasp_assist_m = assist_m;
    SaltScene s(0, o);
    const Pose beside = close_beside(s, 0.03);
    const TrialResult r = s.env.result();
    ASSERT_EQ(r.grasp_attempts.size(), 1u);
    const GraspAttempt& a = r.grasp_attempts[0];
    EXPECT_NEAR(a.offset_tcp_m.x(), -0.03, 1e-3) << "the offset is where the fingers met it, not where it was centred";
    if (assist_m < 0.01) {  // 5 mm of assist does not reach 1 cm outside the box
      EXPECT_FALSE(a.grasped);
      EXPECT_FALSE(a.assisted);
      continue;
    }
    EXPECT_TRUE(a.grasped);
    EXPECT_TRUE(a.assisted);
    ASSERT_EQ(s.env.world().robot.held, s.bottle);
    // Held centred between the fingers: its grasp point is at the TCP.
    EXPECT_LT(s.env.world().grasp_point_in_tcp(s.bottle).norm(), 1e-9);
    EXPECT_LT((s.env.world().pose(s.bottle) * s.env.world().object(s.bottle).shape.grasp_local - beside.translation()).norm(), 1e-9);
    const GraspSummary g = summarize_grasps({r.grasp_attempts});
    EXPECT_EQ(g.first_grasped, 1);
    EXPECT_EQ(g.first_assisted, 1);
    EXPECT_EQ(g.assisted, 1);
  }
  // A grasp inside the box needs no assist, with or without one.
  SimOptions o = testing::without_idle_stop("add_salt");
  o.grasp_assist_m = 0.05;
  SaltScene s(0, o);
  close_beside(s, 0.0);
  const TrialResult r = s.env.result();
  ASSERT_EQ(r.grasp_attempts.size(), 1u);
  EXPECT_TRUE(r.grasp_attempts[0].grasped);
  EXPECT_FALSE(r.grasp_attempts[0].assisted);
}

TEST(GraspAttempts, TheTrialKeepsTheLayoutTheRobotStartedOn) {
  SaltScene s(0);
  const Vec3 bottle_at_start = s.env.world().pose(s.bottle).translation();
  EXPECT_TRUE(s.env.result().objects_at_start.empty());  // nothing before the robot's first step
  drive(s.env, make_pose(s.grasp_point, top_down(0)), 0.08, 40);
  ASSERT_LT(s.env.world().object(s.bottle).parent, 0);  // on the table: its pose is its base pose
  s.env.mutable_world().object(s.bottle).T_parent_obj.translation() += Vec3(0.1, 0, 0);  // moved by hand
  drive(s.env, make_pose(s.grasp_point, top_down(0)), 0.08, 5);
  const TrialResult r = s.env.result();
  ASSERT_EQ(r.objects_at_start.size(), static_cast<size_t>(s.env.world().num_objects()));
  EXPECT_EQ(r.objects_at_start[s.bottle].name, "salt_bottle");
  EXPECT_LT((r.objects_at_start[s.bottle].position_m - bottle_at_start).norm(), 1e-12);  // not where it was moved
  s.env.reset(1);
  EXPECT_TRUE(s.env.result().objects_at_start.empty());
}

TEST(GraspAttempts, ClosingOnlyPartwayIsNotAnAttempt) {
  SaltScene s(0);
  const double bottle_width = s.env.world().object(s.bottle).shape.grasp_width;
  drive(s.env, make_pose(s.grasp_point + Vec3(0, 0, 0.1), top_down(0)), bottle_width + 0.01, 30);
  EXPECT_TRUE(s.env.result().grasp_attempts.empty());
  drive(s.env, make_pose(s.grasp_point + Vec3(0, 0, 0.1), top_down(0)), 0.0, 15);  // 10 cm above it
  const auto attempts = s.env.result().grasp_attempts;
  ASSERT_EQ(attempts.size(), 1u);
  EXPECT_FALSE(attempts[0].grasped);
  EXPECT_NEAR(attempts[0].offset_tcp_m.z(), 0.1, 1e-3);  // TCP z points down, out of the tool
}

TEST(GraspAttempts, AClosingThatBeginsInsideTheObjectsWidthIsNotAnAttempt) {
  SaltScene s(0);
  const double bottle_width = s.env.world().object(s.bottle).shape.grasp_width;
  const Pose above = make_pose(s.grasp_point + Vec3(0, 0, 0.1), top_down(0));
  drive(s.env, above, 0.08, 30);
  drive(s.env, above, 0.0, 15);  // a miss in the air: an attempt
  ASSERT_EQ(s.env.result().grasp_attempts.size(), 1u);
  // Half open, well inside the bottle's width, and shut again: the fingers cannot take it from
  // there (a grasp needs the gap to reach the width from at most kGraspWidthToleranceM inside).
  drive(s.env, above, bottle_width - 0.01, 15);
  drive(s.env, above, 0.0, 15);
  EXPECT_EQ(s.env.result().grasp_attempts.size(), 1u);
  // Opened past the width, the next closing is an attempt again.
  drive(s.env, above, bottle_width + 0.005, 15);
  drive(s.env, above, 0.0, 15);
  EXPECT_EQ(s.env.result().grasp_attempts.size(), 2u);
}

TEST(GraspAttempts, SummaryMeasuresTheFirstAttemptOfEachTrial) {
  auto attempt = [](double x, double y, double z, bool grasped, double yaw = 0) {
    GraspAttempt a;
    a.object = 0;
    a.offset_tcp_m = Vec3(x, y, z);
    a.grasped = grasped;
    a.yaw_error_deg = yaw;
    return a;
  };
  GraspAttempt nothing;  // no graspable object in the world: counted, but has no offset
  const GraspSummary g = summarize_grasps({{attempt(0, 0.002, 0, true)},
                                           {attempt(0.03, 0.02, 0, false), attempt(0, 0, 0, true)},
                                           {},
                                           {attempt(0, -0.016, 0.03, false, 40)},
                                           {nothing}});
  EXPECT_EQ(g.attempts, 5);
  EXPECT_EQ(g.grasped, 2);
  EXPECT_EQ(g.trials_without_attempt, 1);
  EXPECT_EQ(g.first_attempts, 4);
  EXPECT_EQ(g.first_grasped, 1);  // the second trial's later grasp does not count as its first
  // First offsets (mm): (0, 2, 0), (30, 20, 0), (0, -16, 30).
  EXPECT_NEAR(g.first_mean_offset_mm.x(), 10.0, 1e-9);
  EXPECT_NEAR(g.first_mean_offset_mm.y(), 2.0, 1e-9);
  EXPECT_NEAR(g.first_mean_offset_mm.z(), 10.0, 1e-9);
  EXPECT_NEAR(g.first_sd_offset_mm.x(), std::sqrt(200.0), 1e-9);  // (100 + 400 + 100) / 3
  EXPECT_NEAR(g.first_sd_offset_mm.y(), std::sqrt(648.0 / 3), 1e-9);
  EXPECT_EQ(g.first_out_x, 1);
  EXPECT_EQ(g.first_out_y, 2);
  EXPECT_EQ(g.first_out_z, 1);
  EXPECT_EQ(g.first_out_yaw, 1);
}

}  // namespace
}  // namespace histpol::sim
