// Pours and dumps: where the contents left the tool against the nearest container, for the
// expert's rollouts and for a pour moved beside the bowl, and their summary over trials.
#include <gtest/gtest.h>

#include <cmath>

#include "tests/libcore/sim/sim_steps.hpp"

namespace histpol::sim {
namespace {

using testing::drive;
using testing::run_expert;
using testing::without_idle_stop;

bool has_event(const SimEnv& env, EventType type) {
  for (const Event& e : env.last_events())
    if (e.type == type && !e.by_hand) return true;
  return false;
}

TEST(Pours, TheExpertsPourLandsInTheBowlNearItsAxis) {
  SimEnv env(without_idle_stop("add_salt"));
  const TrialResult r = run_expert(env, 3);
  ASSERT_TRUE(r.success);
  ASSERT_EQ(r.pours.size(), 1u);
  const PourRecord& p = r.pours[0];
  EXPECT_TRUE(p.caught);
  EXPECT_EQ(p.tool, "salt_bottle");
  EXPECT_EQ(p.container, "bowl");
  EXPECT_LT(p.offset_m.head<2>().norm(), p.opening_radius_m);
  EXPECT_GT(p.offset_m.z(), 0.0);  // the mouth is above the rim when the salt leaves it
  EXPECT_DOUBLE_EQ(p.opening_radius_m, env.world().object(env.world().find("bowl")).shape.inner_half);
}

TEST(Pours, TheExpertsThreeDumpsAllLandInTheBowl) {
  SimEnv env(without_idle_stop("three_scoop"));
  const TrialResult r = run_expert(env, 4);
  ASSERT_TRUE(r.success);
  ASSERT_EQ(r.pours.size(), 3u);
  for (const PourRecord& p : r.pours) {
    EXPECT_TRUE(p.caught);
    EXPECT_EQ(p.tool, "shovel");
    EXPECT_LT(p.offset_m.head<2>().norm(), p.opening_radius_m);
  }
}

TEST(Pours, APourBesideTheBowlIsAMissMeasuredFromTheNearestRim) {
  // The expert's own rollout, to learn where it holds the bottle when it pours.
  SimEnv env(without_idle_stop("add_salt"));
  env.reset(3);
  Expert expert = env.make_expert();
  Pose pour_pose;
  while (!env.done()) {
    env.step(expert.act(env.world()));
    if (has_event(env, EventType::Pour)) {
      pour_pose = env.world().robot.tcp;
      break;
    }
  }
  ASSERT_FALSE(env.done());
  const Vec3 on_target = env.result().pours.at(0).offset_m;

  // The same episode up to the grasp, then the pour 15 cm further along x: upright there first,
  // then tilting in place, so the mouth passes the pour angle at the shifted spot.
  SimEnv shifted(without_idle_stop("add_salt"));
  shifted.reset(3);
  Expert again = shifted.make_expert();
  while (!shifted.done() && shifted.world().robot.held < 0) shifted.step(again.act(shifted.world()));
  ASSERT_GE(shifted.world().robot.held, 0);
  const Vec3 lift = shifted.world().robot.tcp.translation() + Vec3(0, 0, 0.12);
  const double shift = pour_pose.translation().x() > 0.55 ? -0.15 : 0.15;  // stay inside the workspace
  const Vec3 beside = pour_pose.translation() + Vec3(shift, 0, 0);
  const double width = shifted.world().robot.width_m;
  drive(shifted, make_pose(lift, shifted.world().robot.tcp.rotation()), width, 30);
  drive(shifted, make_pose(beside, shifted.world().robot.tcp.rotation()), width, 40);
  drive(shifted, make_pose(beside, pour_pose.rotation()), width, 40);
  const TrialResult r = shifted.result();
  ASSERT_EQ(r.pours.size(), 1u);
  const PourRecord& miss = r.pours[0];
  EXPECT_FALSE(miss.caught);
  EXPECT_GT(miss.offset_m.head<2>().norm(), miss.opening_radius_m);
  // The recorded container is the one nearest the spout, and the bowl got no salt.
  const World& w = shifted.world();
  const Vec3 spout = w.pose(w.find(miss.container)) * Vec3(0, 0, w.object(w.find(miss.container)).shape.height) + miss.offset_m;
  EXPECT_EQ(w.nearest_container(spout, w.find("salt_bottle")), w.find(miss.container));
  ASSERT_EQ(miss.container, "bowl");  // seed 3: the cup is farther from the shifted spout
  EXPECT_NEAR(miss.offset_m.x() - on_target.x(), shift, 0.03);
  EXPECT_EQ(w.object(w.find("bowl")).contents, 0);
  const PourSummary s = summarize_pours({r.pours});
  EXPECT_EQ(s.pours, 1);
  EXPECT_EQ(s.caught, 0);
  EXPECT_NEAR(s.mean_miss_distance_mm, 1000.0 * (miss.offset_m.head<2>().norm() - miss.opening_radius_m), 1e-9);
}

TEST(Pours, SummaryCountsCatchesAndMeasuresOffsetsAndMisses) {
  auto pour = [](double x, double y, double z, bool caught, const std::string& container = "bowl") {
    PourRecord p;
    p.caught = caught;
    p.container = container;
    p.offset_m = Vec3(x, y, z);
    p.opening_radius_m = 0.04;
    return p;
  };
  const PourSummary s = summarize_pours({{pour(0.01, 0, 0.05, true)},
                                         {},
                                         {pour(0.07, 0, 0.05, false), pour(0, -0.02, 0.02, true, "cup")},
                                         {pour(0.1, 0, 0, false, "")}});  // no container in the scene
  EXPECT_EQ(s.pours, 4);
  EXPECT_EQ(s.caught, 2);
  EXPECT_EQ(s.caught_by, (std::map<std::string, int>{{"bowl", 1}, {"cup", 1}}));
  EXPECT_EQ(s.trials_without_pour, 1);
  // Offsets (mm) of the three pours with a container: (10, 0, 50), (70, 0, 50), (0, -20, 20).
  EXPECT_NEAR(s.mean_offset_mm.x(), 80.0 / 3, 1e-9);
  EXPECT_NEAR(s.mean_offset_mm.y(), -20.0 / 3, 1e-9);
  EXPECT_NEAR(s.mean_offset_mm.z(), 40.0, 1e-9);
  EXPECT_NEAR(s.sd_offset_mm.z(), std::sqrt(200.0), 1e-9);  // (100 + 100 + 400) / 3
  EXPECT_NEAR(s.mean_miss_distance_mm, 30.0, 1e-9);          // 70 mm from the axis, 40 mm opening
}

}  // namespace
}  // namespace histpol::sim
