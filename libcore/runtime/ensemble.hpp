// Temporal ensembling of overlapping action chunks (ACT; RISE's EnsembleBuffer, reference-
// implementation.md Sec. 1.6). Chunks are keyed by the control step their first action is for;
// the actions due at a step are combined with weights by age (age = step - chunk start):
//   new  the newest chunk only          old  the oldest chunk only
//   avg  uniform                        act  w = exp(-k * age), k = 0.01 (RISE's `act`)
//   hato w = tau^age, tau = 0.5
// xyz and the gripper width are weighted means; the 6D rotation is averaged in 6D and then
// re-orthonormalised (rotation6d.hpp rotation_from_6d).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

namespace histpol::runtime {

using Action10 = Eigen::Matrix<double, 10, 1>;  // xyz + rot6d + gripper width (de-normalised)

enum class EnsembleMode { kNew, kOld, kAvg, kAct, kHato };
EnsembleMode parse_ensemble_mode(const std::string& name);  // new | old | avg | act | hato
const char* ensemble_mode_name(EnsembleMode mode);

struct EnsembleOptions {
  EnsembleMode mode = EnsembleMode::kAct;
  double k = 0.01;    // act
  double tau = 0.5;   // hato
};

// Normalised weights for actions of the given ages (sorted oldest chunk first, i.e. ages
// descending), as RISE's EnsembleBuffer.get_action computes them.
std::vector<double> ensemble_weights(const EnsembleOptions& options, const std::vector<int64_t>& ages);

// Weighted combination of 10-D actions; the rotation part is re-orthonormalised.
Action10 combine_actions(const std::vector<Action10>& actions, const std::vector<double>& weights);

class TemporalEnsemble {
 public:
  explicit TemporalEnsemble(EnsembleOptions options = {}) : options_(options) {}
  void clear() { chunks_.clear(); }
  // chunk[h] is the action for step start + h.
  void add(int64_t start_step, std::vector<Action10> chunk);
  // The combined action for `step`, or nothing when no chunk covers it. Chunks that end before
  // `step` are dropped (steps are asked for in increasing order).
  std::optional<Action10> at(int64_t step);
  // How many chunks contributed to the last at().
  int contributors() const { return contributors_; }

 private:
  struct Chunk {
    int64_t start = 0;
    std::vector<Action10> actions;
  };
  EnsembleOptions options_;
  std::deque<Chunk> chunks_;  // by start step, oldest first
  int contributors_ = 0;
};

}  // namespace histpol::runtime
