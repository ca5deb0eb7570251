// Temporal ensembling: weights by age, 6D rotation averaging.
#include "libcore/runtime/ensemble.hpp"

#include <cmath>

#include "libcore/base/error.hpp"
#include "libcore/dataset/rotation6d.hpp"

namespace histpol::runtime {

EnsembleMode parse_ensemble_mode(const std::string& name) {
  if (name == "new") return EnsembleMode::kNew;
  if (name == "old") return EnsembleMode::kOld;
  if (name == "avg") return EnsembleMode::kAvg;
  if (name == "act") return EnsembleMode::kAct;
  if (name == "hato") return EnsembleMode::kHato;
  throw Error("unknown ensemble mode '" + name + "'", ErrorContext{"", {}, "ensemble", "use new, old, avg, act or hato"});
}

const char* ensemble_mode_name(EnsembleMode mode) {
  switch (mode) {
    case EnsembleMode::kNew: return "new";
    case EnsembleMode::kOld: return "old";
    case EnsembleMode::kAvg: return "avg";
    case EnsembleMode::kAct: return "act";
    case EnsembleMode::kHato: return "hato";
  }
  return "?";
}

std::vector<double> ensemble_weights(const EnsembleOptions& o, const std::vector<int64_t>& ages) {
  const size_t n = ages.size();
  std::vector<double> w(n, 0.0);
  if (n == 0) return w;
  switch (o.mode) {
    case EnsembleMode::kNew: w[n - 1] = 1; return w;
    case EnsembleMode::kOld: w[0] = 1; return w;
    case EnsembleMode::kAvg: std::fill(w.begin(), w.end(), 1.0); break;
    case EnsembleMode::kAct:
      for (size_t i = 0; i < n; ++i) w[i] = std::exp(-o.k * static_cast<double>(ages[i]));
      break;
    case EnsembleMode::kHato:
      for (size_t i = 0; i < n; ++i) w[i] = std::pow(o.tau, static_cast<double>(ages[i]));
      break;
  }
  double sum = 0;
  for (double x : w) sum += x;
  for (double& x : w) x /= sum;
  return w;
}

Action10 combine_actions(const std::vector<Action10>& actions, const std::vector<double>& weights) {
  Action10 mean = Action10::Zero();
  for (size_t i = 0; i < actions.size(); ++i) mean += weights[i] * actions[i];
  const Eigen::Matrix<double, 6, 1> r6 = mean.segment<6>(3);
  mean.segment<6>(3) = dataset::rotation_to_6d(dataset::rotation_from_6d(r6));
  return mean;
}

void TemporalEnsemble::add(int64_t start, std::vector<Action10> chunk) {
  if (chunk.empty()) return;
  if (!chunks_.empty() && start <= chunks_.back().start)
    throw Error("action chunks must be added in increasing start step", ErrorContext{"", start, "ensemble", {}});
  chunks_.push_back({start, std::move(chunk)});
}

std::optional<Action10> TemporalEnsemble::at(int64_t step) {
  while (!chunks_.empty() && chunks_.front().start + static_cast<int64_t>(chunks_.front().actions.size()) <= step)
    chunks_.pop_front();
  std::vector<Action10> due;
  std::vector<int64_t> ages;
  for (const Chunk& c : chunks_) {
    const int64_t h = step - c.start;
    if (h < 0 || h >= static_cast<int64_t>(c.actions.size())) continue;
    due.push_back(c.actions[static_cast<size_t>(h)]);
    ages.push_back(h);
  }
  contributors_ = static_cast<int>(due.size());
  if (due.empty()) return std::nullopt;
  return combine_actions(due, ensemble_weights(options_, ages));
}

}  // namespace histpol::runtime
