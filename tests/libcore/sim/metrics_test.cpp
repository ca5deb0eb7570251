// SR / DA / AL / accumulated SR, checked against the paper's own Table II numbers.
#include <gtest/gtest.h>

#include "libcore/sim/metrics.hpp"

namespace histpol::sim {
namespace {

// A trial that passes `passed` decisions and then (if it has more) gets the next one wrong.
TrialResult trial(int n, int passed, bool success) {
  TrialResult t;
  t.num_decisions = n;
  for (int k = 1; k <= passed; ++k) t.decisions.push_back({k, "right", true, k});
  if (passed < n) t.decisions.push_back({passed + 1, "wrong", false, passed + 1});
  t.success = success;
  return t;
}

// RISE on Swap-Easy (Tab. II): accumulated SR 80/40/40/30/15 %, SR 15 %, DA 71 %, AL 2.05.
TEST(Metrics, ReproducesThePapersSwapEasyRiseRow) {
  std::vector<TrialResult> trials;
  const int passed_counts[] = {4, 8, 0, 2, 3};  // trials failing at D1..D5
  for (int k = 0; k < 5; ++k)
    for (int i = 0; i < passed_counts[k]; ++i) trials.push_back(trial(5, k, false));
  for (int i = 0; i < 3; ++i) trials.push_back(trial(5, 5, true));
  ASSERT_EQ(trials.size(), 20u);
  const Metrics m = compute_metrics(trials);
  EXPECT_NEAR(m.sr, 0.15, 1e-12);
  EXPECT_NEAR(m.al, 2.05, 1e-12);
  EXPECT_NEAR(m.da, 41.0 / 58.0, 1e-12);  // 71 %
  const std::vector<double> acc = {0.8, 0.4, 0.4, 0.3, 0.15};
  ASSERT_EQ(m.accumulated_sr.size(), acc.size());
  for (size_t k = 0; k < acc.size(); ++k) EXPECT_NEAR(m.accumulated_sr[k], acc[k], 1e-12);
}

// HistRISE on Swap-Hard (Tab. II): accumulated 100/100/100/100/90/80/80 %, DA 97 %, AL 6.5.
TEST(Metrics, ReproducesThePapersSwapHardHistRiseRow) {
  std::vector<TrialResult> trials;
  for (int i = 0; i < 2; ++i) trials.push_back(trial(7, 4, false));
  for (int i = 0; i < 2; ++i) trials.push_back(trial(7, 5, false));
  for (int i = 0; i < 16; ++i) trials.push_back(trial(7, 7, true));
  const Metrics m = compute_metrics(trials);
  EXPECT_NEAR(m.al, 6.5, 1e-12);
  EXPECT_NEAR(m.da, 130.0 / 134.0, 1e-12);
  EXPECT_NEAR(m.sr, 0.8, 1e-12);
}

TEST(Metrics, DecisionsAfterTheFirstMistakeDoNotCount) {
  TrialResult t = trial(3, 0, false);
  t.decisions.push_back({2, "late", true, 5});
  const Metrics m = compute_metrics({t});
  EXPECT_EQ(m.decisions_made, 1);
  EXPECT_EQ(m.decisions_correct, 0);
  EXPECT_DOUBLE_EQ(m.al, 0.0);
}

TEST(Metrics, ChanceAccuracyOfUniformChoices) {
  EXPECT_DOUBLE_EQ(chance_decision_accuracy({2}), 0.5);
  EXPECT_NEAR(chance_decision_accuracy({3, 2}), 0.5 / (4.0 / 3.0), 1e-12);
  EXPECT_NEAR(chance_decision_accuracy({2, 2, 2}), 0.875 / 1.75, 1e-12);
}

}  // namespace
}  // namespace histpol::sim
