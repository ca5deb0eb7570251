// The deploy report: the paper's metrics (SR, DA, AL, accumulated SR per decision point;
// docs/metrics.md) per policy and task, per-trial results, policy and tracker rates, the
// tracker's lag and the safety counters. Written as JSON; printed as a table laid out like the
// paper's Table I / II (rows = policies, columns = tasks).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "libcore/runtime/safety.hpp"
#include "libcore/sim/metrics.hpp"

namespace histpol::runtime {

struct TrialReport {
  uint64_t seed = 0;
  bool success = false;
  int num_decisions = 0;
  std::vector<sim::DecisionRecord> decisions;
  std::vector<sim::GraspAttempt> grasp_attempts;  // empty in reports written before they were recorded
  std::vector<sim::PourRecord> pours;             // likewise
  std::vector<sim::PlacementRecord> placements;   // likewise
  std::vector<sim::DipRecord> dips;               // likewise
  bool timed_out = false;                         // the time limit ended it while the robot acted (false in older reports)
  std::vector<sim::ObjectPlacement> objects_at_start;  // the layout the robot started on (empty in older reports)
  int frames = 0, preload_frames = 0;
  int64_t queries = 0;
  double lag_mean = 0;
  int64_t lag_max = 0;
  SafetyCounters safety;
};

struct DeployReport {
  std::string label;                // the table's row name (default: the policy name)
  std::string policy;               // hist-act, act, ..., expert
  std::string bundle;               // where the policy came from
  std::string task;
  std::string tracking = "sync";    // sync | async
  int track_step = 8, latency_frames = 0, inference_every = 4;
  std::string lag_fill = "truncate";  // how the policy saw frames not tracked yet (truncate | hold)
  std::string act_latent;             // ACT's CVAE latent at inference (zero | sample); empty: no CVAE
  std::string ensemble = "act";
  bool preload = true;
  uint64_t seed = 0;                // trial k ran on seed + k
  double max_episode_s = 0;         // the trials' time limit (robot phase)
  double grasp_assist_m = 0;        // the simulator's grasp assist (a diagnostic; 0: the real grasp)
  double slip_probability = 0;      // the simulator's slips (a disturbance; 0: none)
  bool depth_noise = false;         // the simulator's depth artefacts (as sim record --depth-noise)
  sim::Metrics metrics;
  std::vector<TrialReport> trials;
  double policy_hz = 0;             // predictions per second of policy compute
  double tracker_hz = 0;            // frames per second of tracker compute
  double runtime_hz = 0;            // control steps per second of runtime compute (incl. sync tracking, waits)
  double lag_mean = 0;              // frames of [0, t) the track history lacked at a query
  int64_t lag_max = 0;
  int64_t queries = 0, steps = 0, frames = 0;
  int64_t rejected_chunks = 0, starved_steps = 0, missing_frames = 0;
  SafetyCounters safety;
  double elapsed_s = 0;

  bool grasps_recorded = true;       // false for reports written before grasp attempts were
  sim::GraspSummary grasps() const;  // over the trials' grasp attempts
  bool pours_recorded = true;        // false for reports written before pours were
  sim::PourSummary pour_summary() const;
  bool placements_recorded = true;   // false for reports written before placements and dips were
  sim::PlacementSummary placement_summary() const;
  sim::DipSummary dip_summary() const;
  bool timeouts_recorded = true;     // false for reports written before time-outs were
  int timed_out_trials() const;
  sim::DecisionSummary decision_summary() const;  // per decision point, over the trials' decisions

  nlohmann::json to_json() const;
  static DeployReport from_json(const nlohmann::json& j);  // throws histpol::Error on a bad report
};

void write_report(const std::filesystem::path& path, const DeployReport& report);  // atomic
DeployReport read_report(const std::filesystem::path& path);

// One row per report label, one column group per task (in order of first appearance):
// SR, DA, AL and the accumulated SR at D1..Dn. Cells a policy has no report for show "-"; DA
// shows "n/a" when no trial reached a decision.
std::string format_table(const std::vector<DeployReport>& reports);
// Rates, lag, safety counters and time-outs, one line per report, then each decision point's
// right / reached, how the report's grasps missed and, for tasks that pour or dump, how many
// pours the containers caught.
std::string format_runtime_lines(const std::vector<DeployReport>& reports);
// Whether SR differs from the first report of the same task by more than chance: one line per
// later report of that task, with Fisher's exact test (two-sided) on successes out of trials.
// Empty when no task has two reports.
std::string format_significance(const std::vector<DeployReport>& reports);

}  // namespace histpol::runtime
