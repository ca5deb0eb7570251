// The deploy report: JSON round trip, and the Table I layout of several reports side by side.
#include <gtest/gtest.h>

#include <cmath>

#include "libcore/base/error.hpp"
#include "libcore/runtime/report.hpp"

namespace histpol::runtime {
namespace {

DeployReport make(const std::string& label, const std::string& task, double sr, double da, std::vector<double> acc) {
  DeployReport r;
  r.label = label;
  r.policy = label == "HistACT" ? "hist-act" : "act";
  r.task = task;
  r.metrics.trials = 20;
  r.metrics.sr = sr;
  r.metrics.da = da;
  r.metrics.decisions_made = 40;
  r.metrics.accumulated_sr = acc;
  for (double a : acc) r.metrics.al += a;
  TrialReport t;
  t.seed = 1000000;
  t.num_decisions = static_cast<int>(acc.size());
  t.decisions = {{1, "grasp bottle", true, 31}, {2, "stop", false, 120}};
  t.frames = 130;
  sim::GraspAttempt miss;
  miss.frame = 12;
  miss.object = 1;
  miss.object_name = "salt_bottle";
  miss.offset_tcp_m = sim::Vec3(0.025, -0.004, 0.01);
  miss.offset_base_m = sim::Vec3(-0.025, -0.004, -0.01);  // top-down, yaw 180 degrees
  sim::GraspAttempt grasp = miss;
  grasp.frame = 40;
  grasp.offset_tcp_m = sim::Vec3(0.002, 0, 0);
  grasp.grasped = true;
  grasp.along_handle_m = 0.012;
  t.grasp_attempts = {miss, grasp};
  sim::PourRecord pour;
  pour.frame = 80;
  pour.tool = "salt_bottle";
  pour.container = "bowl";
  pour.offset_m = sim::Vec3(0.06, 0.01, 0.05);
  pour.opening_radius_m = 0.039;
  t.pours = {pour};
  t.safety.workspace_clips = 3;
  t.objects_at_start = {{"bowl", sim::Vec3(0.45, 0.1, 0.0)}, {"salt_bottle", sim::Vec3(0.35, -0.12, 0.0)}};
  r.trials.push_back(t);
  r.safety.workspace_clips = 3;
  r.lag_mean = 3.5;
  r.lag_max = 7;
  return r;
}

TEST(Report, TrialsKeepTheirStartingLayoutAndTheGraspOffsetInBaseAxes) {
  const DeployReport r = make("HistACT", "add_salt", 0.5, 0.97, {0.95, 0.5});
  const nlohmann::json j = r.to_json();
  const nlohmann::json& trial = j.at("trials").at(0);
  ASSERT_EQ(trial.at("objects_at_start").size(), 2u);
  EXPECT_EQ(trial.at("objects_at_start")[1].at("name"), "salt_bottle");
  EXPECT_NEAR(trial.at("objects_at_start")[1].at("position_m")[1].get<double>(), -0.12, 1e-12);
  EXPECT_NEAR(trial.at("grasp_attempts")[0].at("offset_base_mm")[0].get<double>(), -25.0, 1e-9);
  const DeployReport back = DeployReport::from_json(j);
  ASSERT_EQ(back.trials[0].objects_at_start.size(), 2u);
  EXPECT_EQ(back.trials[0].objects_at_start[0].name, "bowl");
  EXPECT_NEAR(back.trials[0].objects_at_start[0].position_m.x(), 0.45, 1e-12);
  EXPECT_NEAR(back.trials[0].grasp_attempts[0].offset_base_m.z(), -0.01, 1e-12);
  nlohmann::json old = j;  // written before either was recorded: an empty layout, zero offsets
  old.at("trials").at(0).erase("objects_at_start");
  for (auto& g : old.at("trials").at(0).at("grasp_attempts")) g.erase("offset_base_mm");
  const DeployReport old_back = DeployReport::from_json(old);
  EXPECT_TRUE(old_back.trials[0].objects_at_start.empty());
  EXPECT_EQ(old_back.trials[0].grasp_attempts[0].offset_base_m, sim::Vec3::Zero());
  EXPECT_NEAR(old_back.trials[0].grasp_attempts[0].offset_tcp_m.x(), 0.025, 1e-12);
}

TEST(Report, JsonRoundTripKeepsEveryField) {
  DeployReport r = make("HistACT", "add_salt", 0.5, 0.97, {0.95, 0.5});
  r.tracking = "async";
  r.policy_hz = 41.5;
  r.tracker_hz = 130.25;
  r.missing_frames = 2;
  r.lag_fill = "hold";
  r.act_latent = "sample";
  const nlohmann::json j = r.to_json();
  EXPECT_EQ(j.at("lag_frames").at("max"), 7);
  EXPECT_EQ(j.at("lag_fill"), "hold");
  EXPECT_EQ(j.at("metrics").at("accumulated_sr").size(), 2u);
  const DeployReport back = DeployReport::from_json(j);
  EXPECT_EQ(back.to_json(), j);
  EXPECT_EQ(back.trials[0].decisions[1].choice, "stop");
  EXPECT_FALSE(back.trials[0].decisions[1].correct);
  EXPECT_THROW(DeployReport::from_json(nlohmann::json{{"format", "something-else"}}), Error);
  nlohmann::json old = j;  // written before lag_fill existed: those runs truncated
  old.erase("lag_fill");
  EXPECT_EQ(DeployReport::from_json(old).lag_fill, "truncate");
  EXPECT_EQ(j.at("act_latent"), "sample");
  old.erase("act_latent");  // written before ACT's latent existed: no CVAE
  EXPECT_EQ(DeployReport::from_json(old).act_latent, "");
  ASSERT_EQ(back.trials[0].grasp_attempts.size(), 2u);
  EXPECT_NEAR(back.trials[0].grasp_attempts[0].offset_tcp_m.x(), 0.025, 1e-12);
  EXPECT_TRUE(back.trials[0].grasp_attempts[1].grasped);
  EXPECT_NEAR(back.trials[0].grasp_attempts[1].along_handle_m, 0.012, 1e-12);
  EXPECT_EQ(j.at("grasps").at("first_grasped"), 0);
  EXPECT_EQ(j.at("grasps").at("first_missed_outside").at("x"), 1);
  EXPECT_TRUE(back.grasps_recorded);
  nlohmann::json before_grasps = j;  // written before grasp attempts were recorded
  before_grasps.erase("grasps");
  for (auto& trial : before_grasps.at("trials")) trial.erase("grasp_attempts");
  const DeployReport old_report = DeployReport::from_json(before_grasps);
  EXPECT_FALSE(old_report.grasps_recorded);
  EXPECT_EQ(format_runtime_lines({old_report}).find("grasps:"), std::string::npos);
  ASSERT_EQ(back.trials[0].pours.size(), 1u);
  EXPECT_NEAR(back.trials[0].pours[0].offset_m.x(), 0.06, 1e-12);
  EXPECT_NEAR(back.trials[0].pours[0].opening_radius_m, 0.039, 1e-12);
  EXPECT_EQ(back.trials[0].pours[0].container, "bowl");
  EXPECT_EQ(j.at("pours").at("caught"), 0);
  EXPECT_NEAR(j.at("pours").at("mean_miss_distance_mm").get<double>(), std::hypot(60.0, 10.0) - 39.0, 1e-9);
  EXPECT_NE(format_runtime_lines({back}).find("pours: 0 of 1 caught by a container, 0 trials"), std::string::npos);
  DeployReport caught = back;
  caught.trials[0].pours[0].caught = true;
  EXPECT_NE(format_runtime_lines({caught}).find("pours: 1 of 1 caught by a container (bowl 1), 0 trials"), std::string::npos);
  EXPECT_EQ(caught.to_json().at("pours").at("caught_by").at("bowl"), 1);
  nlohmann::json before_pours = j;  // written before pours were recorded
  before_pours.erase("pours");
  for (auto& trial : before_pours.at("trials")) trial.erase("pours");
  const DeployReport no_pours = DeployReport::from_json(before_pours);
  EXPECT_FALSE(no_pours.pours_recorded);
  EXPECT_TRUE(no_pours.trials[0].pours.empty());
  EXPECT_EQ(format_runtime_lines({no_pours}).find("pours:"), std::string::npos);
  EXPECT_TRUE(back.timeouts_recorded);
  EXPECT_NE(format_runtime_lines({back}).find("watchdog holds; 0 timed out\n"), std::string::npos);
  DeployReport clocked = back;
  clocked.trials[0].timed_out = true;
  const DeployReport clocked_back = DeployReport::from_json(clocked.to_json());
  EXPECT_TRUE(clocked_back.trials[0].timed_out);
  EXPECT_EQ(clocked_back.timed_out_trials(), 1);
  EXPECT_NE(format_runtime_lines({clocked_back}).find("; 1 timed out\n"), std::string::npos);
  nlohmann::json before_timeouts = j;  // written before time-outs were recorded: say nothing
  for (auto& trial : before_timeouts.at("trials")) trial.erase("timed_out");
  const DeployReport no_timeouts = DeployReport::from_json(before_timeouts);
  EXPECT_FALSE(no_timeouts.timeouts_recorded);
  EXPECT_EQ(format_runtime_lines({no_timeouts}).find("timed out"), std::string::npos);
  nlohmann::json broken = j;
  broken.erase("metrics");
  EXPECT_THROW(DeployReport::from_json(broken), Error);
}

TEST(Report, AGraspAssistedReportSaysSoInEveryRowAndRoundTrips) {
  DeployReport r = make("HistACT", "add_salt", 0.5, 0.97, {0.95, 0.5});
  r.trials[0].grasp_attempts[1].assisted = true;
  r.grasp_assist_m = 0.03;
  const nlohmann::json j = r.to_json();
  EXPECT_NEAR(j.at("grasp_assist_m").get<double>(), 0.03, 1e-12);
  EXPECT_EQ(j.at("grasps").at("assisted"), 1);
  const DeployReport back = DeployReport::from_json(j);
  EXPECT_EQ(back.to_json(), j);
  EXPECT_TRUE(back.trials[0].grasp_attempts[1].assisted);
  EXPECT_FALSE(back.trials[0].grasp_attempts[0].assisted);
  EXPECT_NE(format_table({back}).find("HistACT [grasp assist 30 mm] |"), std::string::npos) << format_table({back});
  const std::string lines = format_runtime_lines({back});
  EXPECT_EQ(lines.rfind("HistACT [grasp assist 30 mm] on add_salt", 0), 0u) << lines;
  EXPECT_NE(lines.find("1 of 2 attempts took an object (1 only by the assist)"), std::string::npos) << lines;
  nlohmann::json old = j;  // written before the assist existed: the real grasp
  old.erase("grasp_assist_m");
  for (auto& g : old.at("trials").at(0).at("grasp_attempts")) g.erase("assisted");
  const DeployReport old_back = DeployReport::from_json(old);
  EXPECT_EQ(old_back.grasp_assist_m, 0.0);
  EXPECT_FALSE(old_back.trials[0].grasp_attempts[1].assisted);
  EXPECT_EQ(format_table({old_back}).find("assist"), std::string::npos);
  EXPECT_EQ(format_runtime_lines({old_back}).find("assist"), std::string::npos);
}

TEST(Report, TablePutsPoliciesInRowsAndTasksInColumns) {
  const std::string table = format_table({make("ACT", "add_salt", 0.2, 0.36, {0.4, 0.2}),
                                          make("HistACT", "add_salt", 0.5, 0.97, {0.95, 0.5}),
                                          make("HistACT", "three_scoop", 0.95, 1.0, {1.0, 1.0, 0.95})});
  const std::string expected =
      "        | add_salt  (acc. SR at D1..D2)  | three_scoop  (acc. SR at D1..D3)\n"
      "Method  |     SR    DA    AL    D1    D2 |     SR    DA    AL    D1    D2    D3\n"
      "--------+--------------------------------+-------------------------------------\n"
      "ACT     |    20%   36%  0.60   40%   20% |      -     -     -     -     -     -\n"
      "HistACT |    50%   97%  1.45   95%   50% |    95%  100%  2.95  100%  100%   95%\n";
  EXPECT_EQ(table, expected) << table;
}

TEST(Report, TableSaysWhenNoTrialReachedADecision) {
  DeployReport never_started = make("ACT", "three_scoop", 0.0, 0.0, {0.0, 0.0, 0.0});
  never_started.metrics.decisions_made = 0;
  const std::string table = format_table({never_started, make("HistACT", "three_scoop", 0.34, 0.94, {0.37, 0.34, 0.34})});
  EXPECT_NE(table.find("ACT     |     0%   n/a  0.00    0%    0%    0%\n"), std::string::npos) << table;
  EXPECT_NE(table.find("HistACT |    34%   94%  1.05   37%   34%   34%\n"), std::string::npos) << table;
}

TEST(Report, RuntimeLinesCarryRatesLagAndSafety) {
  DeployReport r = make("HistACT", "add_salt", 0.5, 0.97, {0.95, 0.5});
  r.policy_hz = 12.5;
  const std::string line = format_runtime_lines({r});
  EXPECT_NE(line.find("policy 12.5 Hz"), std::string::npos) << line;
  EXPECT_NE(line.find("lag 3.50 frames mean, 7 max"), std::string::npos) << line;
  EXPECT_NE(line.find("3 clips"), std::string::npos) << line;
  EXPECT_NE(line.find("grasps: 1 of 2 attempts took an object, 0 trials never closed; first attempts: 0 of 1 grasped, "
                      "offset in the TCP frame (25, -4, 10) +- (0, 0, 0) mm, misses outside x/y/z/yaw 1/0/0/0"),
            std::string::npos) << line;
}

TEST(Report, DecisionsPerPointAndThoseATimeOutLeftPendingAreInTheJsonAndTheRuntimeLines) {
  DeployReport r = make("HistACT", "add_salt", 0.5, 0.5, {0.95, 0.5});  // trial 0: D1 right, D2 "stop"
  TrialReport pending = r.trials[0];  // D1 right, then the clock ran out before D2
  pending.decisions.pop_back();
  pending.timed_out = true;
  TrialReport right = r.trials[0];
  right.decisions.back() = {2, "stop after one pour", true, 118};
  r.trials = {r.trials[0], pending, right, right};
  r.metrics.trials = 4;
  const nlohmann::json j = r.to_json();
  const nlohmann::json& d = j.at("decisions");
  ASSERT_EQ(d.at("points").size(), 2u);
  EXPECT_EQ(d.at("points")[0].at("made"), 4);
  EXPECT_EQ(d.at("points")[0].at("correct"), 4);
  EXPECT_EQ(d.at("points")[1].at("made"), 3);
  EXPECT_EQ(d.at("points")[1].at("correct"), 2);
  EXPECT_EQ(d.at("points")[1].at("wrong_choices").at("stop"), 1);
  EXPECT_EQ(d.at("points")[1].at("pending_at_time_out"), 1);
  EXPECT_DOUBLE_EQ(d.at("da_time_outs_wrong").get<double>(), 6.0 / 8.0);
  const DeployReport back = DeployReport::from_json(j);  // recomputed from the trials
  EXPECT_EQ(back.to_json(), j);
  const std::string lines = format_runtime_lines({back});
  EXPECT_NE(lines.find("decisions: D1 4/4, D2 2/3 (stop 1) right; 1 pending at a time-out (D2 1); "
                       "DA with them counted wrong 75.0%"),
            std::string::npos)
      << lines;
  r.trials = {right};  // nothing pending: no stricter DA to give
  EXPECT_NE(format_runtime_lines({r}).find("decisions: D1 1/1, D2 1/1 right; 0 pending at a time-out\n"), std::string::npos);
  nlohmann::json old = r.to_json();  // written before time-outs were recorded: nothing said of them
  for (auto& trial : old.at("trials")) trial.erase("timed_out");
  const std::string old_lines = format_runtime_lines({DeployReport::from_json(old)});
  EXPECT_NE(old_lines.find("decisions: D1 1/1, D2 1/1 right\n"), std::string::npos) << old_lines;
}

TEST(Report, PlacementsAndDipsRoundTripAndAreSummedUpInTheRuntimeLines) {
  DeployReport r = make("HistACT", "three_scoop", 0.5, 0.9, {0.9, 0.5, 0.2});
  r.trials[0].placements = {{300, "shovel", "table", "candy_bin", sim::Vec3(0.03, -0.04, 0)},
                            {310, "toy_a", "coaster_1", "coaster_1", sim::Vec3(0.002, 0, 0)}};
  r.trials[0].dips = {{100, true, sim::Vec3(0.01, 0, 0.02), sim::Vec3(0.07, 0.05, 0.036)},
                      {200, false, sim::Vec3(0.08, -0.01, 0.03), sim::Vec3(0.07, 0.05, 0.036)}};
  const nlohmann::json j = r.to_json();
  EXPECT_EQ(j.at("placements").at("on_table"), 1);
  EXPECT_NEAR(j.at("placements").at("table_mean_distance_mm").get<double>(), 50.0, 1e-9);
  EXPECT_EQ(j.at("dips").at("missed_outside").at("x"), 1);
  EXPECT_EQ(j.at("dips").at("missed_outside").at("y"), 0);
  const DeployReport back = DeployReport::from_json(j);
  EXPECT_EQ(back.to_json(), j);
  ASSERT_EQ(back.trials[0].placements.size(), 2u);
  EXPECT_EQ(back.trials[0].placements[1].support, "coaster_1");
  EXPECT_NEAR(back.trials[0].placements[0].offset_m.y(), -0.04, 1e-12);
  ASSERT_EQ(back.trials[0].dips.size(), 2u);
  EXPECT_FALSE(back.trials[0].dips[1].loaded);
  EXPECT_NEAR(back.trials[0].dips[1].zone_m.z(), 0.036, 1e-12);
  const std::string lines = format_runtime_lines({back});
  EXPECT_NE(lines.find("placements: 2 (on coaster_1 1, table 1); those on the table 50 +- 0 mm"), std::string::npos) << lines;
  EXPECT_NE(lines.find("scoops: 2 dips into the candy bin in 1 trials, 1 loaded; the empty ones' blade at (80, -10, 30)"),
            std::string::npos)
      << lines;
  nlohmann::json old = j;  // written before placements and dips were recorded: no such lines
  old.erase("placements");
  old.erase("dips");
  for (auto& trial : old.at("trials")) {
    trial.erase("placements");
    trial.erase("dips");
  }
  const DeployReport old_back = DeployReport::from_json(old);
  EXPECT_FALSE(old_back.placements_recorded);
  EXPECT_TRUE(old_back.trials[0].dips.empty());
  EXPECT_EQ(format_runtime_lines({old_back}).find("placements:"), std::string::npos);
  EXPECT_EQ(format_runtime_lines({old_back}).find("scoops:"), std::string::npos);
}

TEST(Report, SignificanceComparesEachReportWithTheFirstOfItsTask) {
  DeployReport act = make("ACT", "add_salt", 0.1, 0.2, {0.1, 0.1}), hist = make("HistACT", "add_salt", 0.8, 0.9, {0.85, 0.8});
  hist.trials.clear();  // no per-trial records: the count comes from SR x trials
  act.trials.clear();
  const std::string s = format_significance({act, hist, make("HistACT", "three_scoop", 0.95, 1.0, {1.0, 1.0, 0.95})});
  // 16/20 against 2/20: p = 1.66e-05 (significance_test.cpp). three_scoop has one report only.
  EXPECT_NE(s.find("add_salt: HistACT SR 16/20 vs ACT 2/20: p = 1.7e-05"), std::string::npos) << s;
  EXPECT_EQ(s.find("three_scoop"), std::string::npos) << s;
  EXPECT_EQ(format_significance({act}), "");
  // With per-trial records the successes are counted, not rounded from SR.
  DeployReport one = make("HistACT", "add_salt", 0.5, 0.97, {0.95, 0.5});
  one.metrics.trials = 1;
  one.trials[0].success = true;
  DeployReport none = one;
  none.label = "ACT";
  none.trials[0].success = false;
  EXPECT_NE(format_significance({none, one}).find("SR 1/1 vs ACT 0/1: p = 1"), std::string::npos);
}

}  // namespace
}  // namespace histpol::runtime
