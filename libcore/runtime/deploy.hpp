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
  double max_episode_s = 150.0, idle_stop_s = 5.0;  // sim::SimOptions
  std::filesystem::path record;        // empty: no recording; else a store (created if missing)
  std::string label;                   // table row name (default: the policy name)
  std::string bundle;                  // provenance only
  bool progress = true;
  std::function<void(int trial, const TrialReport&)> on_trial_done;
};

DeployReport run_deploy(const DeployOptions& options, ChunkPolicy& policy);

}  // namespace histpol::runtime
