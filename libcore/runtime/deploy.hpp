// The `histpol deploy` stage on the simulator: Options in, a DeployReport out. Trial k runs on
// seed + k (default seed 1,000,000: far from `histpol sim record`'s 0, 1, ... training seeds),
// through DeployRuntime and sim::evaluate; --record writes every rollout as a store episode.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

#include "libcore/runtime/deploy_runtime.hpp"
#include "libcore/runtime/report.hpp"

namespace histpol::runtime {

constexpr uint64_t kDefaultDeploySeed = 1000000;

struct DeployOptions {
  std::string task;                    // sim:TASK
  int trials = 20;                     // the paper's 20 trials per task
  uint64_t seed = kDefaultDeploySeed;  // trial k uses seed + k
  RuntimeOptions runtime;
  // sim::SimOptions. A trial's robot phase ends (as a stop) after max_episode_s; 0 derives it
  // from the demonstrations (trial_time_limit_s), so a stalled policy does not run for minutes.
  double max_episode_s = 0, idle_stop_s = 5.0;
  // sim::SimOptions::grasp_assist_m: a diagnostic that scores decisions apart from the grasp's
  // precision (docs/metrics.md, "The grasp assist"). 0: the real grasp, as in every benchmark.
  double grasp_assist_m = 0;
  // sim::SimOptions::slip_probability: closings that squeeze the object out of the fingers (a
  // disturbance that tests whether a policy takes it again). 0: none, as in every benchmark.
  double slip_probability = 0;
  // sim::SimOptions::depth_noise: the depth artefacts `sim record --depth-noise` adds. A policy
  // should be deployed under the sensing its demonstrations were recorded with: the tracker's
  // points, and so the object tokens, depend on where depth is missing.
  bool depth_noise = false;
  std::filesystem::path record;        // empty: no recording; else a store (created if missing)
  std::string label;                   // table row name (default: the policy name)
  std::string bundle;                  // provenance only
  bool progress = true;
  std::function<void(int trial, const TrialReport&)> on_trial_done;
};

// max_episode_s if set; else twice the longest demonstration's robot phase (at least 10 s), or
// 150 s when the policy knows no demonstrations (scripted policies, old bundles).
double trial_time_limit_s(double max_episode_s, const PolicySpec& spec);

DeployReport run_deploy(const DeployOptions& options, ChunkPolicy& policy);

}  // namespace histpol::runtime
