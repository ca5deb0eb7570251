// The evaluation loop: reset, feed the pre-loaded frames, act until the episode ends, score.
#include "libcore/sim/evaluate.hpp"

#include <chrono>

namespace histpol::sim {

EvaluateSummary evaluate(const EvaluateOptions& options, Policy& policy) {
  const auto start = std::chrono::steady_clock::now();
  EvaluateSummary summary;
  SimEnv env(options.sim);
  for (uint64_t seed : options.seeds) {
    env.reset(seed);
    policy.reset(seed, env);
    auto observe = [&] {
      if (options.render) return env.observe();
      Observation obs;
      obs.frame = env.frame();
      obs.preload = env.in_preload();
      obs.tcp = to_pose7(env.world().robot.tcp);
      obs.gripper_width_m = env.world().robot.width_m;
      return obs;
    };
    while (env.in_preload()) {
      policy.observe_preload(observe());
      env.step_preload();
    }
    while (!env.done()) env.step(policy.act(observe()));
    summary.frames += env.frame() + 1;
    summary.trials.push_back(env.result());
  }
  summary.metrics = compute_metrics(summary.trials);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace histpol::sim
