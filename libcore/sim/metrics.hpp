// The paper's evaluation metrics (Sec. IV-A, Tab. I and II), defined in docs/metrics.md:
// SR (success rate), DA (decision accuracy), AL (average length: decision stages reached) and
// the accumulated SR per decision point.
#pragma once

#include <vector>

#include "libcore/sim/task.hpp"

namespace histpol::sim {

struct TrialResult {
  int num_decisions = 0;                 // n of D1..Dn for the task
  std::vector<DecisionRecord> decisions;  // in order; scoring stops at the first wrong one
  bool success = false;
};

struct Metrics {
  int trials = 0;
  double sr = 0;                       // successful trials / trials
  double da = 0;                       // correct decisions / decisions made
  double al = 0;                       // mean number of leading correct decisions
  std::vector<double> accumulated_sr;  // [k-1]: trials with D1..Dk all correct / trials
  int decisions_made = 0, decisions_correct = 0;
};

Metrics compute_metrics(const std::vector<TrialResult>& trials);

// DA of a policy that picks uniformly among `options_per_decision[k]` options at each Dk (one of
// them right) and whose trial ends at the first wrong choice: E[correct] / E[made].
double chance_decision_accuracy(const std::vector<int>& options_per_decision);

}  // namespace histpol::sim
