// Test helpers that move a SimEnv: the scripted expert's whole rollout, or a fixed command held
// for some control periods.
#pragma once

#include <functional>
#include <string>

#include "libcore/sim/env.hpp"
#include "libcore/sim/evaluate.hpp"

namespace histpol::sim::testing {

// An environment for `task` that ends trials only on stop or the time limit, not when idle.
inline SimOptions without_idle_stop(const std::string& task) {
  SimOptions o;
  o.task = task;
  o.idle_stop_s = 0;
  return o;
}

// The expert's rollout of episode `seed` to its end.
// `on_step`, if given, sees the world after every step.
inline TrialResult run_expert(SimEnv& env, uint64_t seed, const ExpertOptions& options = {},
                              const std::function<void(const World&)>& on_step = {}) {
  env.reset(seed);
  Expert expert = env.make_expert(options);
  while (!env.done()) {
    env.step(expert.act(env.world()));
    if (on_step) on_step(env.world());
  }
  return env.result();
}

// Steps `env` towards `tcp` with `width` for `steps` control periods.
inline void drive(SimEnv& env, const Pose& tcp, double width, int steps) {
  for (int i = 0; i < steps && !env.done(); ++i) {
    Action a;
    a.tcp = tcp;
    a.gripper_width_m = width;
    env.step(a);
  }
}

}  // namespace histpol::sim::testing
