// scripts/swap_hard_first_reach.sh: the margin table of docs/results.md, computed from a deploy
// report written by runtime::write_report, on trials whose layout and reach are set by hand.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "libcore/runtime/report.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/scratch.hpp"

namespace histpol::runtime {
namespace {

namespace fs = std::filesystem;

test::CommandResult run_script(const fs::path& report) {
  return test::run_command("bash " + std::string(HISTPOL_SOURCE_DIR) + "/scripts/swap_hard_first_reach.sh " + report.string());
}

// Two toys and a coaster; the corner is at (0.30, -0.30).
TrialReport trial(sim::Vec3 toy0, sim::Vec3 toy1) {
  TrialReport t;
  t.objects_at_start = {{"coaster_0", sim::Vec3(0.5, 0.0, 0.0)}, {"toy_0", toy0}, {"toy_1", toy1}};
  return t;
}

sim::GraspAttempt attempt(const std::string& toy, sim::Vec3 offset_base_m, double height_m, bool grasped) {
  sim::GraspAttempt a;
  a.object_name = toy;
  a.offset_base_m = offset_base_m;
  a.offset_tcp_m = sim::Vec3(0, 0, height_m);  // TCP z points down: + is above the grasp point
  a.grasped = grasped;
  return a;
}

DeployReport swap_report() {
  DeployReport r;
  r.policy = "hist-act";
  r.task = "swap_hard";
  // Margin 0.17: toy_0 0.20 from the corner, toy_1 0.37. The TCP closes 20 mm past toy_0 toward
  // toy_1 (the grasp point is 20 mm behind it along -y).
  TrialReport a = trial({0.30, -0.10, 0}, {0.30, 0.07, 0});
  a.grasp_attempts = {attempt("toy_0", {0, -0.020, -0.005}, 0.005, false)};
  // Margin 0.30 with the nearer toy listed second: toy_1 is the expert's. Grasped with the TCP
  // 10 mm on its far side from toy_0.
  TrialReport b = trial({0.30, 0.10, 0}, {0.30, -0.20, 0});
  b.grasp_attempts = {attempt("toy_1", {0, 0.010, 0}, 0.0, true), attempt("toy_1", {0, 0, 0}, 0.0, true)};
  // Margin 0.05 (0.20 against 0.25): a closing 10 cm above toy_0 (no offset counted), and one at
  // the other toy.
  TrialReport c = trial({0.30, -0.10, 0}, {0.45, -0.10, 0});
  c.grasp_attempts = {attempt("toy_0", {0.3, 0.3, -0.1}, 0.10, false)};
  TrialReport d = c;
  d.grasp_attempts = {attempt("toy_1", {0, 0, 0}, 0.0, true)};
  TrialReport never = trial({0.30, 0.10, 0}, {0.30, -0.20, 0});  // margin 0.30, never closed
  // Margin 0.01 (0.20 against 0.21) with the toys at right angles seen from the corner: the unit
  // vectors differ by (1, -1), so a shift of 0.01 / 2 flips the rule. Grasped dead centre.
  TrialReport e = trial({0.30, -0.10, 0}, {0.51, -0.30, 0});
  e.grasp_attempts = {attempt("toy_0", {0, 0, 0}, 0.0, true)};
  r.trials = {a, b, c, d, never, e};
  return r;
}

TEST(SwapHardFirstReach, TabulatesTheFirstAttemptByMargin) {
  const fs::path path = test::scratch_path("first_reach.json");
  write_report(path, swap_report());
  const test::CommandResult r = run_script(path);
  ASSERT_EQ(r.code, 0) << r.err << "\n(jq is installed by scripts/install-deps.sh)";
  EXPECT_NE(r.out.find("| 0–0.1 | 3 | 2 (67 %) | 2 | 1: +0 ± 0 mm |"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| 0.1–0.15 | 0 | 0 (0 %) | 0 | – |"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| 0.15–0.2 | 1 | 0 (0 %) | 1 | 1: +20 ± 0 mm |"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| 0.25–1 | 2 | 1 (50 %) | 1 | 1: -10 ± 0 mm |"), std::string::npos) << r.out;
}

// The second table: which layouts the training shift can flip. Toys on one bearing from the
// corner (a, b, never) keep their margin under any shift; c and d (unit vectors (0, 1) and
// (0.6, 0.8)) flip at 0.05 / 0.8 = 0.0625; e at 0.005.
TEST(SwapHardFirstReach, TabulatesTheFirstAttemptByTheShiftThatFlipsTheRule) {
  const fs::path path = test::scratch_path("first_reach_flip.json");
  write_report(path, swap_report());
  const test::CommandResult r = run_script(path);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("| 0–0.01 | 1 | 1 (100 %) | 1 |\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| 0.01–0.02 | 0 | 0 (0 %) | 0 |\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| 0.05–0.1 | 2 | 1 (50 %) | 1 |\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| ≥ 0.1 or none | 3 | 1 (33 %) | 2 |\n"), std::string::npos) << r.out;
}

TEST(SwapHardFirstReach, RefusesOtherTasksAndReportsWithoutALayout) {
  DeployReport salt = swap_report();
  salt.task = "add_salt";
  const fs::path salt_path = test::scratch_path("first_reach_salt.json");
  write_report(salt_path, salt);
  const test::CommandResult wrong_task = run_script(salt_path);
  EXPECT_EQ(wrong_task.code, 1);
  EXPECT_NE(wrong_task.err.find("not a swap_hard deploy report"), std::string::npos) << wrong_task.err;
  DeployReport old = swap_report();
  for (TrialReport& t : old.trials) t.objects_at_start.clear();
  const fs::path old_path = test::scratch_path("first_reach_old.json");
  write_report(old_path, old);
  const test::CommandResult no_layout = run_script(old_path);
  EXPECT_EQ(no_layout.code, 1);
  EXPECT_NE(no_layout.err.find("no objects_at_start"), std::string::npos) << no_layout.err;
}

}  // namespace
}  // namespace histpol::runtime
