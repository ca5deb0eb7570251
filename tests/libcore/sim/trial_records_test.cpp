// Placements and scoop dips: the expert's rollouts (every dip loads, every toy lands on the
// coaster it was put on), a dip driven beside the scoop zone and a toy put down beside its
// coaster, and the summaries over trials.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "libcore/sim/trial_records.hpp"
#include "tests/libcore/sim/sim_steps.hpp"

namespace histpol::sim {
namespace {

using testing::drive;
using testing::run_expert;
using testing::without_idle_stop;

// Steps the expert of episode `seed` until the gripper holds something.
void expert_until_held(SimEnv& env, uint64_t seed) {
  env.reset(seed);
  Expert expert = env.make_expert();
  while (!env.done() && env.world().robot.held < 0) env.step(expert.act(env.world()));
  ASSERT_GE(env.world().robot.held, 0);
}

// The TCP pose, at the current orientation, that puts the held object's point `p_held` (in the
// held object's frame) at `target` (base frame).
Pose tcp_putting(const World& w, const Vec3& p_held_in_tcp, const Vec3& target) {
  const Pose& tcp = w.robot.tcp;
  return make_pose(target - tcp.rotation() * p_held_in_tcp, tcp.rotation());
}

TEST(TrialRecords, TheExpertsThreeScoopsAreThreeLoadedDipsInsideTheZone) {
  SimEnv env(without_idle_stop("three_scoop"));
  const TrialResult r = run_expert(env, 4);
  ASSERT_TRUE(r.success);
  ASSERT_EQ(r.dips.size(), 3u);
  const World& w = env.world();
  const ScoopZone zone = scoop_zone(w.object(w.find("candy_bin")));
  for (const DipRecord& d : r.dips) {
    EXPECT_TRUE(d.loaded);
    EXPECT_TRUE(zone.contains(d.blade_m)) << d.blade_m.transpose();
    EXPECT_DOUBLE_EQ(d.zone_m.x(), zone.half_x);
    EXPECT_DOUBLE_EQ(d.zone_m.z(), zone.max_z);
  }
  EXPECT_LT(r.dips[0].frame, r.dips[1].frame);
  // The shovel is put down once, on the table.
  ASSERT_EQ(r.placements.size(), 1u);
  EXPECT_EQ(r.placements[0].object, "shovel");
  EXPECT_EQ(r.placements[0].support, "table");
  const DipSummary s = summarize_dips({r.dips});
  EXPECT_EQ(s.dips, 3);
  EXPECT_EQ(s.loaded, 3);
  EXPECT_EQ(s.out_x + s.out_y + s.out_z, 0);
}

TEST(TrialRecords, ADipBesideTheZoneIsEmptyAndMeasuredAtItsLowest) {
  SimEnv env(without_idle_stop("three_scoop"));
  expert_until_held(env, 4);
  const World& w = env.world();
  const int shovel = w.robot.held;
  ASSERT_EQ(w.object(shovel).spec.kind, Kind::Shovel);
  const ObjectState& bin = w.object(w.find("candy_bin"));
  const Pose T_bin = w.pose(w.find("candy_bin"));
  const Vec3 blade_in_tcp = w.robot.tcp.inverse() * shovel_blade_point(w.object(shovel), w.pose(shovel));
  const double width = w.robot.width_m;
  // Down just beyond the bin's wall along its y (outside the zone, within the dip margin) to half
  // the bin's height, then back up.
  const Vec3 beside(0.0, bin.spec.dims[1] + 0.01, 0.5 * bin.shape.height);
  const Vec3 above = beside + Vec3(0, 0, 0.15);
  drive(env, tcp_putting(w, blade_in_tcp, T_bin * above), width, 40);
  drive(env, tcp_putting(w, blade_in_tcp, T_bin * beside), width, 30);
  drive(env, tcp_putting(w, blade_in_tcp, T_bin * above), width, 30);
  const TrialResult r = env.result();
  ASSERT_EQ(r.dips.size(), 1u);
  const DipRecord& d = r.dips[0];
  EXPECT_FALSE(d.loaded);
  EXPECT_NEAR(d.blade_m.y(), beside.y(), 0.002);
  EXPECT_NEAR(d.blade_m.z(), beside.z(), 0.002);
  EXPECT_NEAR(d.blade_m.x(), 0.0, 0.002);
  EXPECT_FALSE(w.object(shovel).loaded);
  const DipSummary s = summarize_dips({r.dips, {}});
  EXPECT_EQ(s.dips, 1);
  EXPECT_EQ(s.loaded, 0);
  EXPECT_EQ(s.trials_with_dip, 1);
  EXPECT_EQ(s.out_y, 1);
  EXPECT_EQ(s.out_x, 0);
  EXPECT_EQ(s.out_z, 0);
  EXPECT_NEAR(s.missed_mean_blade_mm.y(), 1000.0 * d.blade_m.y(), 1e-9);
}

// With a handle grasp spread the expert takes the shovel off its middle, and carries the blade
// into the scoop zone all the same: the later skills are planned from where it was taken.
TEST(TrialRecords, AnExpertTakingTheShovelOffCentreStillLoadsEveryDip) {
  SimEnv env(without_idle_stop("three_scoop"));
  ExpertOptions options;
  options.handle_grasp_spread_m = 0.015;
  double widest = 0;
  for (uint64_t seed = 0; seed < 6; ++seed) {
    const TrialResult r = run_expert(env, seed, options);
    EXPECT_TRUE(r.success) << "seed " << seed;
    ASSERT_FALSE(r.grasp_attempts.empty());
    const double along = r.grasp_attempts[0].along_handle_m;
    EXPECT_LT(std::abs(along), 0.015 + 0.005) << "seed " << seed;  // the spread, plus the waypoint noise
    EXPECT_LT(std::abs(r.grasp_attempts[0].offset_tcp_m.x()), 0.005);  // on the handle, wherever along it
    widest = std::max(widest, std::abs(along));
    ASSERT_EQ(r.dips.size(), 3u) << "seed " << seed;
    for (const DipRecord& d : r.dips) EXPECT_TRUE(d.loaded) << "seed " << seed;
  }
  EXPECT_GT(widest, 0.006);  // the grasps did spread
  const TrialResult middle = run_expert(env, 0);  // without it the expert takes the middle
  ASSERT_FALSE(middle.grasp_attempts.empty());
  EXPECT_LT(std::abs(middle.grasp_attempts[0].along_handle_m), 0.004);
}

TEST(TrialRecords, TheExpertsSwapHardPlacementsLandWhereItPutThem) {
  SimEnv env(without_idle_stop("swap_hard"));
  const TrialResult r = run_expert(env, 2);
  ASSERT_TRUE(r.success);
  ASSERT_EQ(r.placements.size(), 3u);  // A to the corner, B onto A's coaster, A onto B's
  EXPECT_EQ(r.placements[0].support, "table");
  EXPECT_GT(r.placements[0].offset_m.head<2>().norm(), 0.1);  // the corner is far from every coaster
  for (int k = 1; k < 3; ++k) {
    const PlacementRecord& p = r.placements[k];
    EXPECT_EQ(p.support.rfind("coaster_", 0), 0u) << p.support;
    EXPECT_EQ(p.nearest, p.support);
    EXPECT_LT(p.offset_m.head<2>().norm(), 0.005);
    EXPECT_EQ(p.offset_m.z(), 0.0);
  }
  EXPECT_NE(r.placements[1].object, r.placements[0].object);  // B, then A again
  EXPECT_EQ(r.placements[2].object, r.placements[0].object);
}

TEST(TrialRecords, AToyPutDownBesideItsCoasterLandsOnTheTableMeasuredFromIt) {
  SimEnv env(without_idle_stop("swap_hard"));
  expert_until_held(env, 2);
  const World& w = env.world();
  const int toy = w.robot.held;
  // 80 mm beside the coaster it was taken from, on the side away from the other coasters.
  int nearest = -1;  // just lifted off it: the coaster horizontally nearest to the toy
  double best = 1e9;
  for (int j = 0; j < w.num_objects(); ++j)
    if (w.object(j).spec.kind == Kind::Coaster) {
      const double d = (w.pose(j).translation() - w.pose(toy).translation()).head<2>().norm();
      if (d < best) best = d, nearest = j;
    }
  ASSERT_GE(nearest, 0);
  ASSERT_LT(best, 0.01);
  Vec3 others = Vec3::Zero();
  for (int j = 0; j < w.num_objects(); ++j)
    if (w.object(j).spec.kind == Kind::Coaster && j != nearest) others += w.pose(j).translation() / 2.0;
  Vec3 away = w.pose(nearest).translation() - others;
  away.z() = 0;
  away.normalize();
  const Vec3 toy_in_tcp = w.robot.tcp.inverse() * w.pose(toy).translation();
  const Vec3 target = w.pose(nearest).translation() + 0.08 * away + Vec3(0, 0, 0.01);
  const double width = w.robot.width_m;
  drive(env, tcp_putting(w, toy_in_tcp, target + Vec3(0, 0, 0.1)), width, 40);
  drive(env, tcp_putting(w, toy_in_tcp, target), width, 30);
  drive(env, w.robot.tcp, 0.09, 20);  // open: the toy drops onto the table
  const TrialResult r = env.result();
  ASSERT_EQ(r.placements.size(), 1u);
  const PlacementRecord& p = r.placements[0];
  EXPECT_EQ(p.object, w.object(toy).spec.name);
  EXPECT_EQ(p.support, "table");
  EXPECT_EQ(p.nearest, w.object(nearest).spec.name);
  EXPECT_NEAR(p.offset_m.x(), 0.08 * away.x(), 0.003);
  EXPECT_NEAR(p.offset_m.y(), 0.08 * away.y(), 0.003);
  const PlacementSummary s = summarize_placements({r.placements, {}});
  EXPECT_EQ(s.placements, 1);
  EXPECT_EQ(s.on_table, 1);
  EXPECT_EQ(s.landed_on.at("table"), 1);
  EXPECT_NEAR(s.table_mean_distance_mm, 1000.0 * p.offset_m.norm(), 1e-9);
  EXPECT_EQ(s.table_sd_distance_mm, 0.0);
}

}  // namespace
}  // namespace histpol::sim
