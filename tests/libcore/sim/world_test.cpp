// Interaction rules of the kinematic world: grasping, dropping, containment, pouring.
#include <gtest/gtest.h>

#include "libcore/sim/world.hpp"

namespace histpol::sim {
namespace {

const ObjectSpec kCup{"cup", Kind::Cup, {0.026, 0.036, 0.08, 0.004}, 0xD03A2F, kDots, 1};
const ObjectSpec kBigCup{"big", Kind::BigCup, {0.05, 0.058, 0.12, 0.004}, 0xB8BCC4, kMetal, 2};
const ObjectSpec kToy{"toy", Kind::Toy, {2, 0.045, 0, 0}, 0xF2C12E, kSpeckle, 3};
const ObjectSpec kBox{"box", Kind::LidBox, {0.06, 0.075, 0.007, 0}, 0x9C6B3E, kStripes, 4};
const ObjectSpec kLid{"lid", Kind::Lid, {0.064, 0.01, 0.014, 0.025}, 0x9C6B3E, kStripes, 5};
const ObjectSpec kShovel{"shovel", Kind::Shovel, {0.16, 0.08, 0.035, 0}, 0xC0C4CC, kMetal, 6};

// Drives the gripper to `tcp` with `width` for enough steps to get there.
std::vector<Event> drive(World& w, const Pose& tcp, double width, int steps = 30) {
  std::vector<Event> all;
  for (int i = 0; i < steps; ++i) {
    Action a;
    a.tcp = tcp;
    a.gripper_width_m = width;
    auto ev = w.step(a, nullptr, 0.1, i);
    all.insert(all.end(), ev.begin(), ev.end());
  }
  return all;
}

bool has(const std::vector<Event>& ev, EventType t, int object) {
  for (const auto& e : ev)
    if (e.type == t && e.object == object) return true;
  return false;
}

TEST(World, ObjectBetweenClosingFingersAttaches) {
  World w;
  const int toy = w.add_object(kToy, make_pose(Vec3(0.5, 0.1, 0)));
  const Vec3 g = w.pose(toy) * w.object(toy).shape.grasp_local;
  drive(w, make_pose(g + Vec3(0, 0, 0.1), top_down(0)), 0.08);
  drive(w, make_pose(g, top_down(0)), 0.08);
  auto ev = drive(w, make_pose(g, top_down(0)), 0.0, 10);
  EXPECT_TRUE(has(ev, EventType::Grasp, toy));
  EXPECT_EQ(w.robot.held, toy);
  EXPECT_NEAR(w.robot.width_m, w.object(toy).shape.grasp_width, 1e-9);  // fingers stop on it
  drive(w, make_pose(g + Vec3(0, 0, 0.15), top_down(0)), 0.0);
  EXPECT_GT(w.pose(toy).translation().z(), 0.1);
}

// Fingers closing on the shovel's handle `along` metres from its grasp point (towards the end).
struct HandleGrasp {
  bool held = false;
  Vec3 offset_in_tcp = Vec3::Zero();  // the shovel's grasp point, once held
};
HandleGrasp grasp_handle_at(double along) {
  World w;
  const int shovel = w.add_object(kShovel, make_pose(Vec3(0.45, 0.0, 0), rot_z(0.3)));
  const Pose T = w.pose(shovel);
  const Vec3 g = T * (w.object(shovel).shape.grasp_local + Vec3(along, 0, 0));
  const double yaw = 0.3;  // the handle's heading: fingers close across it
  drive(w, make_pose(g + Vec3(0, 0, 0.1), top_down(yaw)), 0.05);
  drive(w, make_pose(g, top_down(yaw)), 0.05);
  drive(w, make_pose(g, top_down(yaw)), 0.0, 10);
  HandleGrasp r;
  r.held = w.robot.held == shovel;
  r.offset_in_tcp = w.robot.tcp.inverse() * (w.pose(shovel) * w.object(shovel).shape.grasp_local);
  return r;
}

TEST(World, AHandleIsTakenAnywhereAlongItsGripLengthAndKeepsWhereItWasHeld) {
  for (double along : {-0.055, -0.035, 0.0, 0.035, 0.055}) {
    const HandleGrasp r = grasp_handle_at(along);
    ASSERT_TRUE(r.held) << along;
    // Held where the fingers closed: the nominal grasp point sits `along` from the TCP, across the palm.
    EXPECT_NEAR(std::abs(r.offset_in_tcp.x()), std::abs(along), 1e-6) << along;
    EXPECT_NEAR(r.offset_in_tcp.y(), 0.0, 1e-6) << along;
  }
  // Past the grip length and the fingers' 2 cm (0.04 + 0.02 m), onto the blade or off the end.
  EXPECT_FALSE(grasp_handle_at(-0.065).held);
  EXPECT_FALSE(grasp_handle_at(0.065).held);
}

TEST(World, ClosingFarFromAnObjectGraspsNothing) {
  World w;
  const int toy = w.add_object(kToy, make_pose(Vec3(0.5, 0.1, 0)));
  drive(w, make_pose(Vec3(0.5, 0.16, 0.02), top_down(0)), 0.0);
  EXPECT_EQ(w.robot.held, -1);
  EXPECT_EQ(w.object(toy).parent, kParentWorld);
  EXPECT_NEAR(w.robot.width_m, 0.0, 1e-9);
}

TEST(World, ReleasedObjectDropsOntoTheSupportBelow) {
  World w;
  const int big = w.add_object(kBigCup, make_pose(Vec3(0.5, -0.1, 0)));
  const int cup = w.add_object(kCup, make_pose(Vec3(0.5, 0.1, 0)));
  const int inner = w.add_object(kCup, make_pose(Vec3(0.5, -0.1, 0.004)));
  w.set_parent(inner, big);
  const Vec3 g = w.pose(cup) * w.object(cup).shape.grasp_local;
  drive(w, make_pose(g, top_down(0)), 0.09);
  drive(w, make_pose(g, top_down(0)), 0.0, 10);
  ASSERT_EQ(w.robot.held, cup);
  // Carry it over the metal cup and let go: it nests in the cup already inside.
  const Pose over = make_pose(Vec3(0.5, -0.1, 0.25), top_down(0));
  drive(w, over, 0.0);
  auto ev = drive(w, over, 0.09, 15);
  EXPECT_TRUE(has(ev, EventType::Release, cup));
  EXPECT_TRUE(has(ev, EventType::Land, cup));
  EXPECT_EQ(w.support_of(cup), inner);
  EXPECT_TRUE(w.is_ancestor(big, cup));
  EXPECT_NEAR(w.pose(cup).translation().z(), 0.004 + 0.45 * 0.08, 1e-9);
}

TEST(World, ToyFallsIntoAnOpenBoxAndLidRestsOnTheRim) {
  World w;
  const int box = w.add_object(kBox, make_pose(Vec3(0.5, 0, 0)));
  const int toy = w.add_object(kToy, make_pose(Vec3(0.5, 0, 0.2)));
  const int lid = w.add_object(kLid, make_pose(Vec3(0.5, 0, 0.3)));
  int support = -3;
  EXPECT_NEAR(w.support_below(toy, &support), 0.007, 1e-9);  // inside, on the floor of the box
  EXPECT_EQ(support, box);
  w.object(toy).T_parent_obj = make_pose(Vec3(0.5, 0, 0.007));  // let it land there
  EXPECT_NEAR(w.support_below(lid, &support), 0.075, 1e-9);  // too wide: on the rim
  EXPECT_EQ(support, box);
}

TEST(World, MovingABoxCarriesItsContents) {
  World w;
  const int box = w.add_object(kBox, make_pose(Vec3(0.5, 0, 0)));
  const int toy = w.add_object(kToy, make_pose(Vec3(0.5, 0, 0.007)));
  w.set_parent(toy, box);
  HandCommand c;
  c.pose = make_pose(Vec3(0.5, 0, 0.11));
  c.grab = box;
  Action hold;
  hold.tcp = w.robot.tcp;
  w.step(hold, &c, 0.1, 0);
  c.grab = -1;
  c.pose = make_pose(Vec3(0.6, 0.2, 0.13));
  w.step(hold, &c, 0.1, 1);
  EXPECT_NEAR((w.pose(toy).translation() - Vec3(0.6, 0.2, 0.027)).norm(), 0.0, 1e-9);
}

TEST(World, TiltingABottleOverABowlPoursOnce) {
  World w;
  const int bowl = w.add_object({"bowl", Kind::Bowl, {0.045, 0.085, 0.065, 0.006}, 0xEDEDED, kSpeckle, 6},
                                make_pose(Vec3(0.5, 0.2, 0)));
  const int bottle = w.add_object({"salt", Kind::Bottle, {0.024, 0.13, 0, 0}, 0x2E7D5B, kStripes, 7},
                                  make_pose(Vec3(0.5, 0.0, 0)));
  const Vec3 g = w.pose(bottle) * w.object(bottle).shape.grasp_local;
  drive(w, make_pose(g, top_down(0)), 0.05);
  drive(w, make_pose(g, top_down(0)), 0.0, 10);
  ASSERT_EQ(w.robot.held, bottle);
  // Tilt 115 degrees about x with the mouth over the bowl.
  const Pose rel = w.robot.tcp.inverse() * w.pose(bottle);
  const Mat3 R = rot_x(-115.0 * M_PI / 180.0);
  const Vec3 mouth(0.5, 0.2, 0.12);
  const Vec3 p = mouth - R * Vec3(0, 0, 0.13);
  auto ev = drive(w, make_pose(p, Mat3::Identity()) * rel.inverse(), 0.0, 20);  // upright beside the bowl
  const auto tilt = drive(w, make_pose(p, R) * rel.inverse(), 0.0, 20);
  ev.insert(ev.end(), tilt.begin(), tilt.end());
  int pours = 0;
  for (const auto& e : ev) pours += e.type == EventType::Pour && e.other == bowl;
  EXPECT_EQ(pours, 1);
  EXPECT_EQ(w.object(bowl).contents, 1);
}

TEST(World, VelocityLimitsBoundEachStep) {
  World w;
  const Vec3 start = w.robot.tcp.translation();
  Action a;
  a.tcp = make_pose(start + Vec3(0.3, 0, 0), top_down(1.5));
  w.step(a, nullptr, 0.1, 0);
  EXPECT_NEAR((w.robot.tcp.translation() - start).norm(), w.limits.max_speed_mps * 0.1, 1e-9);
}

}  // namespace
}  // namespace histpol::sim
