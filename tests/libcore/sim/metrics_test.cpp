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

TrialDecisions decisions_of(const TrialResult& t) { return {t.num_decisions, t.decisions, t.timed_out}; }

// Per point: made / right / the wrong choices, and the decision a time-out left pending.
TEST(Metrics, DecisionsPerPointCountWhatEachTrialReachedAndWhatTheClockLeftPending) {
  std::vector<TrialResult> trials;
  for (int i = 0; i < 3; ++i) trials.push_back(trial(3, 3, true));   // D1-D3 right
  trials.push_back(trial(3, 0, false));                                // D1 "wrong"
  TrialResult stop = trial(3, 1, false);                               // D1 right, D2 "stop"
  stop.decisions.back().choice = "stop";
  trials.push_back(stop);
  trials.push_back(stop);
  TrialResult pending_d2 = trial(3, 1, false);                         // D1 right, then the clock
  pending_d2.decisions.pop_back();
  pending_d2.timed_out = true;
  trials.push_back(pending_d2);
  TrialResult pending_d1;                                               // nothing decided, then the clock
  pending_d1.num_decisions = 3;
  pending_d1.timed_out = true;
  trials.push_back(pending_d1);
  TrialResult wrong_then_clock = trial(3, 2, false);                   // D3 wrong: not pending
  wrong_then_clock.timed_out = true;
  trials.push_back(wrong_then_clock);
  TrialResult done_then_clock = trial(3, 3, true);                     // all decided: nothing pending
  done_then_clock.timed_out = true;
  trials.push_back(done_then_clock);

  std::vector<TrialDecisions> view;
  for (const auto& t : trials) view.push_back(decisions_of(t));
  const DecisionSummary s = summarize_decisions(view);
  ASSERT_EQ(s.points.size(), 3u);
  // D1: every trial but pending_d1 made it (9); one chose "wrong".
  EXPECT_EQ(s.points[0].made, 9);
  EXPECT_EQ(s.points[0].correct, 8);
  EXPECT_EQ(s.points[0].wrong_choices, (std::map<std::string, int>{{"wrong", 1}}));
  EXPECT_EQ(s.points[0].pending_at_time_out, 1);
  // D2: the 3 + 1 successes, the two stops and wrong_then_clock made it; pending_d2 did not.
  EXPECT_EQ(s.points[1].made, 7);
  EXPECT_EQ(s.points[1].correct, 5);
  EXPECT_EQ(s.points[1].wrong_choices, (std::map<std::string, int>{{"stop", 2}}));
  EXPECT_EQ(s.points[1].pending_at_time_out, 1);
  EXPECT_EQ(s.points[2].made, 5);
  EXPECT_EQ(s.points[2].correct, 4);
  EXPECT_EQ(s.points[2].pending_at_time_out, 0);
  EXPECT_EQ(s.pending_at_time_out, 2);
  // The sums are the report's own DA counts.
  const Metrics m = compute_metrics(trials);
  EXPECT_EQ(s.made, m.decisions_made);
  EXPECT_EQ(s.correct, m.decisions_correct);
  EXPECT_EQ(s.made, 21);
  EXPECT_EQ(s.correct, 17);
  EXPECT_DOUBLE_EQ(s.da_time_outs_wrong(), 17.0 / 23.0);
  EXPECT_DOUBLE_EQ(summarize_decisions({}).da_time_outs_wrong(), 0.0);
}

TEST(Metrics, ChanceAccuracyOfUniformChoices) {
  EXPECT_DOUBLE_EQ(chance_decision_accuracy({2}), 0.5);
  EXPECT_NEAR(chance_decision_accuracy({3, 2}), 0.5 / (4.0 / 3.0), 1e-12);
  EXPECT_NEAR(chance_decision_accuracy({2, 2, 2}), 0.875 / 1.75, 1e-12);
}

}  // namespace
}  // namespace histpol::sim
