// The seven tasks: the expert always succeeds with DA = 100%, random choices score near chance,
// and the visual ambiguity is exactly as the paper describes.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "libcore/base/error.hpp"
#include "libcore/sim/env.hpp"
#include "libcore/sim/evaluate.hpp"
#include "tests/libcore/sim/sim_steps.hpp"

namespace histpol::sim {
namespace {

// Runs one episode without rendering (the judge only needs world events).
TrialResult run(const std::string& task, uint64_t seed, bool random, int* frames = nullptr) {
  SimOptions o;
  o.task = task;
  SimEnv env(o);
  env.reset(seed);
  ExpertOptions eo;
  eo.random_decisions = random;
  Expert expert = env.make_expert(eo);
  while (!env.done()) {
    if (env.in_preload()) env.step_preload();
    else env.step(expert.act(env.world()));
  }
  if (frames) *frames = env.frame();
  return env.result();
}

class EveryTask : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryTask, ExpertSucceedsOnTwentySeedsWithPerfectDecisions) {
  std::vector<TrialResult> trials;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    trials.push_back(run(GetParam(), seed, false));
    EXPECT_TRUE(trials.back().success) << "seed " << seed;
  }
  const Metrics m = compute_metrics(trials);
  EXPECT_DOUBLE_EQ(m.sr, 1.0);
  EXPECT_DOUBLE_EQ(m.da, 1.0);
  EXPECT_DOUBLE_EQ(m.al, static_cast<double>(make_task(GetParam())->num_decisions()));
}

// Options per decision point in the expert's program (one right, the rest wrong).
std::vector<int> options_of(const std::string& task) {
  if (task == "add_salt" || task == "one_move") return {3, 2};
  if (task == "three_scoop") return {2, 2, 2};
  if (task == "swap_easy") return {2, 2, 2, 2, 2};
  if (task == "swap_hard") return std::vector<int>(7, 2);
  return {2};
}

TEST_P(EveryTask, RandomDecisionsScoreNearChance) {
  std::vector<TrialResult> trials;
  for (uint64_t seed = 0; seed < 400; ++seed) trials.push_back(run(GetParam(), 1000 + seed, true));
  const Metrics m = compute_metrics(trials);
  const double chance = chance_decision_accuracy(options_of(GetParam()));
  EXPECT_NEAR(m.da, chance, 0.06) << "chance " << chance;
  EXPECT_LT(m.sr, 0.6);
}

TEST_P(EveryTask, SameSeedSameEpisode) {
  int f1 = 0, f2 = 0;
  const TrialResult a = run(GetParam(), 7, false, &f1), b = run(GetParam(), 7, false, &f2);
  EXPECT_EQ(f1, f2);
  ASSERT_EQ(a.decisions.size(), b.decisions.size());
  for (size_t i = 0; i < a.decisions.size(); ++i) EXPECT_EQ(a.decisions[i].frame, b.decisions[i].frame);
}

TEST_P(EveryTask, LayoutVariesWithTheSeed) {
  SimOptions o;
  o.task = GetParam();
  SimEnv a(o), b(o);
  a.reset(1);
  b.reset(2);
  double moved = 0;
  for (int i = 0; i < a.world().num_objects(); ++i)
    moved += (a.world().pose(i).translation() - b.world().pose(i).translation()).norm();
  EXPECT_GT(moved, 0.02);
}

INSTANTIATE_TEST_SUITE_P(Sim, EveryTask, ::testing::ValuesIn(task_names()));

TEST(Tasks, IdleRobotFailsTheFirstDecision) {
  SimOptions o;
  o.task = "add_salt";
  o.idle_stop_s = 2.0;
  SimEnv env(o);
  env.reset(0);
  Action hold;
  hold.tcp = env.world().robot.tcp;
  hold.gripper_width_m = env.world().robot.width_m;
  while (!env.done()) env.step(hold);
  ASSERT_EQ(env.decisions().size(), 1u);
  EXPECT_FALSE(env.decisions()[0].correct);
  EXPECT_EQ(env.stage(), 0);
}

TEST(Tasks, GuessTasksPreloadAHumanHandPhase) {
  for (const char* task : {"guess_easy", "guess_hard"}) {
    SimOptions o;
    o.task = task;
    SimEnv env(o);
    env.reset(5);
    EXPECT_GT(env.preload_frames(), 50) << task;
    bool hand_seen = false;
    while (env.in_preload()) {
      env.step_preload();
      hand_seen |= env.world().hand.visible;
    }
    EXPECT_TRUE(hand_seen);
    EXPECT_FALSE(env.world().hand.visible);  // it leaves before the robot starts
    // The toy ended up in a closed box, and is hidden from the camera.
    const int toy = env.world().find("toy");
    ASSERT_GE(toy, 0);
    const int box = env.world().support_of(toy);
    ASSERT_GE(box, 0);
    EXPECT_EQ(env.world().object(box).spec.kind, Kind::LidBox);
    const Observation obs = env.observe();
    EXPECT_EQ(cv::countNonZero(obs.cameras[0].exact.ids == toy + 1), 0) << task;
  }
}

TEST(Tasks, GuessBoxesLookIdentical) {
  SimOptions o;
  o.task = "guess_hard";
  SimEnv env(o);
  env.reset(2);
  const ObjectSpec& a = env.world().object(env.world().find("box_0")).spec;
  const ObjectSpec& b = env.world().object(env.world().find("box_1")).spec;
  EXPECT_EQ(a.dims, b.dims);
  EXPECT_EQ(a.color_rgb, b.color_rgb);
  EXPECT_EQ(a.texture_style, b.texture_style);
  EXPECT_EQ(a.texture_seed, b.texture_seed);
}

// Salt in the bowl and candies poured into it change no pixel.
TEST(Tasks, PouredContentsAreInvisible) {
  for (const char* task : {"add_salt", "three_scoop"}) {
    SimOptions o;
    o.task = task;
    SimEnv env(o);
    env.reset(4);
    const cv::Mat before = env.observe().cameras[0].color_bgr.clone();
    const int bowl = env.world().find("bowl");
    ASSERT_GE(bowl, 0);
    env.mutable_world().object(bowl).contents = 3;
    const cv::Mat after = env.observe().cameras[0].color_bgr;
    EXPECT_EQ(cv::norm(before, after, cv::NORM_INF), 0.0) << task;
  }
}

// Scooping and pouring are state changes: a scoop loads the shovel (its candies are drawn),
// a dump over the bowl unloads it and adds one to the bowl's hidden count.
TEST(Tasks, ScoopLoadsTheShovelAndEachDumpFillsTheBowl) {
  SimOptions o;
  o.task = "three_scoop";
  SimEnv env(o);
  env.reset(3);
  Expert expert = env.make_expert();
  const int shovel = env.world().find("shovel"), bowl = env.world().find("bowl");
  ASSERT_GE(shovel, 0);
  ASSERT_GE(bowl, 0);
  int scoops = 0, dumps = 0;
  while (!env.done()) {
    env.step(expert.act(env.world()));
    for (const Event& e : env.last_events()) {
      if (e.type == EventType::Scoop) {
        ++scoops;
        EXPECT_TRUE(env.world().object(shovel).show_extra);
      }
      if (e.type == EventType::Dump) {
        ++dumps;
        EXPECT_EQ(e.other, bowl);
        EXPECT_FALSE(env.world().object(shovel).show_extra);
        EXPECT_EQ(env.world().object(bowl).contents, dumps);
      }
      EXPECT_NE(e.type, EventType::Spill);
    }
  }
  EXPECT_EQ(scoops, 3);
  EXPECT_EQ(dumps, 3);
  EXPECT_TRUE(env.success());
}

// Like a teleoperator, the expert works at a different pace each episode, at 10 Hz by default.
TEST(Tasks, ExpertSpeedVariesFromEpisodeToEpisode) {
  SimOptions o;
  o.task = "swap_easy";
  EXPECT_DOUBLE_EQ(o.control_hz, 10.0);
  SimEnv env(o);
  double lo = 10, hi = 0;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    env.reset(seed);
    const double s = env.make_expert().speed_factor();
    EXPECT_GE(s, 0.8);
    EXPECT_LE(s, 1.25);
    lo = std::min(lo, s);
    hi = std::max(hi, s);
  }
  EXPECT_GT(hi - lo, 0.2);
}


// How far beside its first grasp the expert's TCP was when it last stood at approach height
// (9+ cm above the grasp) on the way down, and whether every grasp of the episode took its toy.
struct FirstApproach {
  double beside_m = 0;
  bool all_grasped = false;
  bool success = false;
};

// The expert's swap_hard episode `seed` with these options (on_step: as testing::run_expert).
TrialResult swap_hard_expert(uint64_t seed, const ExpertOptions& options,
                             const std::function<void(const World&)>& on_step = {}, double slip_probability = 0) {
  SimOptions o;
  o.task = "swap_hard";
  o.slip_probability = slip_probability;
  SimEnv env(o);
  return testing::run_expert(env, seed, options, on_step);
}

FirstApproach first_approach_on_swap_hard(uint64_t seed, double approach_offset_m) {
  ExpertOptions eo;
  eo.approach_offset_m = approach_offset_m;
  std::vector<Vec3> tcp_at_frame;  // after frame k's step
  const TrialResult r =
      swap_hard_expert(seed, eo, [&](const World& w) { tcp_at_frame.push_back(w.robot.tcp.translation()); });
  FirstApproach a;
  a.success = r.success;
  a.all_grasped = !r.grasp_attempts.empty();
  for (const GraspAttempt& g : r.grasp_attempts) a.all_grasped = a.all_grasped && g.grasped;
  if (r.grasp_attempts.empty()) return a;
  const int g = std::min<int>(r.grasp_attempts[0].frame, static_cast<int>(tcp_at_frame.size()) - 1);
  const Vec3 grasp = tcp_at_frame[g];
  for (int k = g; k >= 0; --k)
    if (tcp_at_frame[k].z() >= grasp.z() + 0.09) {
      a.beside_m = (tcp_at_frame[k] - grasp).head<2>().norm();
      break;
    }
  return a;
}

// With an approach offset the expert comes down on each toy from beside it, and still takes
// every toy and finishes the swap; without it it comes straight down.
TEST(Tasks, AnExpertApproachingFromBesideTheToyCorrectsOnTheWayDown) {
  double widest = 0;
  for (uint64_t seed = 0; seed < 5; ++seed) {
    const FirstApproach a = first_approach_on_swap_hard(seed, 0.03);
    EXPECT_TRUE(a.success) << "seed " << seed;
    EXPECT_TRUE(a.all_grasped) << "seed " << seed;
    EXPECT_LT(a.beside_m, 0.03 + 0.006) << "seed " << seed;  // the offset, plus waypoint noise and drift
    widest = std::max(widest, a.beside_m);
    const FirstApproach straight = first_approach_on_swap_hard(seed, 0.0);
    EXPECT_TRUE(straight.success) << "seed " << seed;
    EXPECT_LT(straight.beside_m, 0.006) << "seed " << seed;
  }
  EXPECT_GT(widest, 0.012);  // the approaches did come from beside the toys
}

// With regrasp_probability 1 every pick of the swap first closes beside its toy and takes
// nothing, then takes the toy: the attempts alternate miss, grasp, with each miss 30-45 mm off
// across the table and the grasp that follows on the same toy. The swap still succeeds.
TEST(Tasks, AnExpertThatMissesAGraspOpensAndTakesTheToy) {
  for (uint64_t seed = 0; seed < 3; ++seed) {
    ExpertOptions eo;
    eo.regrasp_probability = 1.0;
    const TrialResult r = swap_hard_expert(seed, eo);
    EXPECT_TRUE(r.success) << "seed " << seed;
    ASSERT_EQ(r.grasp_attempts.size(), 6u) << "seed " << seed;  // three picks, each missed once
    for (size_t k = 0; k < r.grasp_attempts.size(); k += 2) {
      const GraspAttempt& miss = r.grasp_attempts[k];
      const GraspAttempt& grasp = r.grasp_attempts[k + 1];
      EXPECT_FALSE(miss.grasped) << "seed " << seed << " pick " << k / 2;
      EXPECT_TRUE(grasp.grasped) << "seed " << seed << " pick " << k / 2;
      EXPECT_EQ(miss.object_name, grasp.object_name) << "seed " << seed << " pick " << k / 2;
      const double beside = miss.offset_base_m.head<2>().norm();
      EXPECT_GT(beside, 0.029) << "seed " << seed << " pick " << k / 2;  // 30-45 mm, plus drift
      EXPECT_LT(beside, 0.046) << "seed " << seed << " pick " << k / 2;
      EXPECT_LT(std::abs(miss.offset_tcp_m.z()), 0.005) << "at grasp height, seed " << seed;
      EXPECT_GT(grasp.frame, miss.frame + 10);  // lift, open, move over, come down: > 1 s at 10 Hz
    }
  }
  // At 0.3 the share of picks missed first is the probability: 60 picks give 18 +- 3.5, so the
  // bounds are more than 2.8 standard deviations out.
  int fumbles = 0, picks = 0;
  ExpertOptions eo;
  eo.regrasp_probability = 0.3;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    const TrialResult r = swap_hard_expert(seed, eo);
    EXPECT_TRUE(r.success) << "seed " << seed;
    for (const GraspAttempt& g : r.grasp_attempts) (g.grasped ? picks : fumbles) += 1;
  }
  EXPECT_EQ(picks, 60);
  EXPECT_GE(fumbles, 8);
  EXPECT_LE(fumbles, 28);
}

// With slip_probability > 0 some closings squeeze the toy out instead of taking it. The fingers
// were on it (the attempt's grasp point inside GraspBox, in yaw), nothing is held, and the toy
// ends 30-45 mm away. The expert's next closing is on the same toy, where it is now; it retries
// up to three times, so at 0.3 the swap succeeds unless a toy slips four times in a row, and the
// share of closings that slip is the probability.
TEST(Tasks, AToySqueezedOutOfTheFingersIsTakenAgainWhereItLanded) {
  int closings = 0, slips = 0, retried = 0;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    std::vector<std::vector<Vec3>> positions;  // after frame k's step, per object
    int world_slips = 0;
    const TrialResult r = swap_hard_expert(
        seed, {},
        [&](const World& w) {
          std::vector<Vec3> p;
          for (int i = 0; i < w.num_objects(); ++i) p.push_back(w.pose(i).translation());
          positions.push_back(p);
          world_slips = w.slips;
        },
        0.3);
    int run = 0, longest_run = 0;
    for (size_t k = 0; k < r.grasp_attempts.size(); ++k) {
      const GraspAttempt& g = r.grasp_attempts[k];
      ++closings;
      EXPECT_TRUE(GraspBox::contains(g.offset_tcp_m)) << "seed " << seed << " attempt " << k;
      EXPECT_LT(g.yaw_error_deg, kGraspMaxYawErrorDeg) << "seed " << seed << " attempt " << k;
      run = g.grasped ? 0 : run + 1;
      longest_run = std::max(longest_run, run);
      if (g.grasped) continue;
      ++slips;
      if (run > 3) continue;  // the fourth in a row: it carries on empty-handed
      ASSERT_LT(k + 1, r.grasp_attempts.size()) << "seed " << seed << ": a slip that was not retried";
      const GraspAttempt& again = r.grasp_attempts[k + 1];
      EXPECT_EQ(again.object, g.object) << "seed " << seed << " attempt " << k;
      const Vec3 moved = positions.at(again.frame - 1).at(g.object) - positions.at(g.frame - 1).at(g.object);
      EXPECT_GT(moved.head<2>().norm(), 0.0299) << "seed " << seed << " attempt " << k;
      EXPECT_LT(moved.head<2>().norm(), 0.0451) << "seed " << seed << " attempt " << k;
      // It rests on the table or on a coaster (8 mm), whichever it slid onto.
      const double z = positions.at(again.frame - 1).at(g.object).z();
      EXPECT_TRUE(std::abs(z) < 1e-9 || std::abs(z - 0.008) < 1e-9) << "seed " << seed << " z " << z;
      EXPECT_GT(again.frame, g.frame + 10) << "lift, open, move over and come down: over 1 s";
      ++retried;
    }
    EXPECT_EQ(world_slips, static_cast<int>(std::count_if(r.grasp_attempts.begin(), r.grasp_attempts.end(),
                                                          [](const GraspAttempt& g) { return !g.grasped; })));
    if (longest_run <= 3) EXPECT_TRUE(r.success) << "seed " << seed;
  }
  // A toy that slipped off its coaster before it was taken still has that coaster as its
  // original one: the judge must not take the table it was grasped from instead (before the fix,
  // seeds 39 and 59 at 0.5 slid the first toy off its coaster, B then went onto that coaster,
  // rightly, and was judged wrong).
  for (uint64_t seed = 20; seed < 60; ++seed) {
    int run = 0, longest_run = 0;
    const TrialResult r = swap_hard_expert(seed, {}, {}, 0.5);
    for (const GraspAttempt& g : r.grasp_attempts) longest_run = std::max(longest_run, run = g.grasped ? 0 : run + 1);
    if (longest_run <= 3) EXPECT_TRUE(r.success) << "seed " << seed << " at 0.5";
  }
  // About 86 closings at 0.3 slip 26 +- 4.3: the bounds are over 2.5 standard deviations out.
  EXPECT_GE(slips, 15);
  EXPECT_LE(slips, 37);
  EXPECT_GT(retried, 10);
}

TEST(Tasks, UnknownTaskIsAnError) { EXPECT_THROW(make_task("juggle"), Error); }

}  // namespace
}  // namespace histpol::sim

namespace histpol::sim {
namespace {

// A policy that never moves: it must fail D1 of every task ("remain idle").
class IdlePolicy : public Policy {
 public:
  Action act(const Observation& obs) override {
    Action a;
    a.tcp = from_pose7(obs.tcp);
    a.gripper_width_m = obs.gripper_width_m;
    return a;
  }
  int preload_frames = 0;
  void observe_preload(const Observation&) override { ++preload_frames; }
};

TEST(Evaluate, ExpertPolicyScoresPerfectlyAndIdleScoresZero) {
  EvaluateOptions o;
  o.sim.task = "guess_hard";
  o.seeds = {1, 2, 3, 4};
  o.render = false;
  ExpertPolicy expert;
  const EvaluateSummary good = evaluate(o, expert);
  EXPECT_DOUBLE_EQ(good.metrics.sr, 1.0);
  EXPECT_DOUBLE_EQ(good.metrics.da, 1.0);
  IdlePolicy idle;
  const EvaluateSummary bad = evaluate(o, idle);
  EXPECT_DOUBLE_EQ(bad.metrics.sr, 0.0);
  EXPECT_DOUBLE_EQ(bad.metrics.da, 0.0);
  EXPECT_GT(idle.preload_frames, 4 * 50);  // it saw the pre-loaded memory
}

// swap_hard's first pick is not a coin: the expert takes the toy nearer the corner, so the first
// reach is one target a policy can see in the first frame (tasks_swap.cpp).
TEST(Tasks, SwapHardExpertFirstMovesTheToyNearerTheCorner) {
  const Eigen::Vector2d corner(0.30, -0.30);
  int firsts[2] = {0, 0};
  for (uint64_t seed = 0; seed < 20; ++seed) {
    SimOptions o;
    o.task = "swap_hard";
    SimEnv env(o);
    env.reset(seed);
    const World& w = env.world();
    const auto to_corner = [&](const char* name) { return (w.pose(w.find(name)).translation().head<2>() - corner).norm(); };
    const std::string nearer = to_corner("toy_0") <= to_corner("toy_1") ? "toy_0" : "toy_1";
    const TrialResult r = run("swap_hard", seed, false);
    ASSERT_FALSE(r.decisions.empty()) << "seed " << seed;
    EXPECT_EQ(r.decisions.front().choice, "grasp " + nearer) << "seed " << seed;
    ++firsts[nearer == "toy_0" ? 0 : 1];
  }
  // Both toys come first in some layouts, so the rule is about position, not the name.
  EXPECT_GT(firsts[0], 0);
  EXPECT_GT(firsts[1], 0);
}

}  // namespace
}  // namespace histpol::sim
