// The scripted expert behind the ChunkPolicy interface (`histpol deploy --scripted expert`): an
// upper bound through the whole runtime (tracking, ensembling, safety) and a stand-in for tests.
// It reads the simulator's true state, so it is attached to the environment at each trial.
#pragma once

#include <deque>
#include <memory>
#include <optional>

#include "libcore/runtime/deploy_runtime.hpp"
#include "libcore/sim/expert.hpp"

namespace histpol::runtime {

// A spec for the expert on `task`: its task-relevant objects (in the simulator's order) are
// tracked, so the tracker runs as for a history-aware policy; horizon 1 by default.
PolicySpec expert_policy_spec(const std::string& task, int camera_width = 640, int camera_height = 480, int horizon = 1);

class ExpertChunkPolicy : public ChunkPolicy, public SimAttachedPolicy {
 public:
  explicit ExpertChunkPolicy(PolicySpec spec, sim::ExpertOptions options = {}) : spec_(std::move(spec)), options_(options) {}
  const PolicySpec& spec() const override { return spec_; }
  void reset(uint64_t seed) override;
  void attach(sim::SimEnv& env) override;
  // Rows for steps t .. t + horizon - 1, t counted from the trial's first predict. The expert is
  // stepped once per control step, in order; with horizon > 1 the rows beyond the next step are
  // planned on the world as it is now (not exact: use horizon 1 and --inference-every 1 for the
  // exact expert).
  std::vector<float> predict(const dataset::Sample& input) override;

 private:
  PolicySpec spec_;
  sim::ExpertOptions options_;
  sim::SimEnv* env_ = nullptr;
  std::unique_ptr<sim::Expert> expert_;
  int64_t first_frame_ = -1;
  int64_t generated_from_ = 0;
  std::deque<Action10> generated_;  // normalised actions for steps generated_from_ ...
};

}  // namespace histpol::runtime
