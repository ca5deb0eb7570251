// Closed-loop evaluation of a policy on the simulator: the paper's protocol (Sec. IV-A) of N
// trials per task on pre-sampled layouts, scored with SR / DA / AL / accumulated SR.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "libcore/sim/env.hpp"

namespace histpol::sim {

// What the deploy stage plugs in. A policy keeps its own history between calls.
class Policy {
 public:
  virtual ~Policy() = default;
  // Called at the start of each trial. `env` is there for privileged baselines (the scripted
  // expert); a learned policy must only use the observations.
  virtual void reset(uint64_t seed, SimEnv& env) {}
  // Pre-loaded frames (the human-hand phase) arrive here before the first act().
  virtual void observe_preload(const Observation& obs) {}
  virtual Action act(const Observation& obs) = 0;
};

struct EvaluateOptions {
  SimOptions sim;                  // task, cameras, limits
  std::vector<uint64_t> seeds;     // one trial per seed (the paper uses 20)
  bool render = true;              // false: observations carry no images (scripted policies)
};

struct EvaluateSummary {
  Metrics metrics;
  std::vector<TrialResult> trials;
  int64_t frames = 0;
  double seconds = 0;
};

EvaluateSummary evaluate(const EvaluateOptions& options, Policy& policy);

// The scripted expert as a Policy (it reads the true world state).
class ExpertPolicy : public Policy {
 public:
  explicit ExpertPolicy(ExpertOptions options = {}) : options_(options) {}
  void reset(uint64_t, SimEnv& env) override {
    env_ = &env;
    expert_ = std::make_unique<Expert>(env.make_expert(options_));
  }
  Action act(const Observation&) override { return expert_->act(env_->world()); }

 private:
  ExpertOptions options_;
  SimEnv* env_ = nullptr;
  std::unique_ptr<Expert> expert_;
};

}  // namespace histpol::sim
