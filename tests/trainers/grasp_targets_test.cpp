// Open-loop grasp targets: closings are found where the demonstrated width starts to fall, each is
// scored from every sample that sees it 2..H-1 steps ahead, and the errors come out in base axes.
#include "trainers/src/grasp_targets.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace histpol::trainers {
namespace {

constexpr int kH = 20;

// One demonstrated episode: the TCP moves along x at 1 cm a frame, holds still while the gripper
// closes (over four frames, as the expert does) at each of `closings`, and widths are open before.
std::vector<double> episode_actions(int frames, const std::vector<int>& closings) {
  std::vector<double> a(static_cast<size_t>(frames) * 10, 0.0);
  double x = 0, width = 0.05;
  for (int f = 0; f < frames; ++f) {
    bool holding = false;
    for (int c : closings) {
      if (f >= c && f < c + 4) width = 0.05 - 0.005 * (f - c + 1), holding = true;
      if (f == c + 8) width = 0.05;  // opened again (a placement): a rise is no closing
    }
    if (!holding) x += 0.01;
    a[f * 10 + 0] = x, a[f * 10 + 1] = 0.2, a[f * 10 + 2] = 0.05, a[f * 10 + 9] = width;
  }
  return a;
}

// The chunk of the sample at frame t, the last action repeated past the end (as the dataset does).
std::vector<double> chunk_at(const std::vector<double>& actions, int t) {
  const int frames = static_cast<int>(actions.size() / 10);
  std::vector<double> c(kH * 10);
  for (int k = 0; k < kH; ++k)
    for (int d = 0; d < 10; ++d) c[k * 10 + d] = actions[std::min(t + k, frames - 1) * 10 + d];
  return c;
}

TEST(GraspTargets, EachClosingIsScoredFromEveryLeadAndTheFirstApart) {
  const std::vector<double> demo = episode_actions(120, {30, 80});
  GraspTargets targets(kH);
  for (int t = 0; t < 120; ++t) {
    std::vector<double> pred = chunk_at(demo, t);
    // The first grasp is predicted 20 mm off along x and 4 mm low; the second on target.
    for (int k = 0; k < kH; ++k)
      if (t + k < 55) pred[k * 10 + 0] += 0.02, pred[k * 10 + 2] -= 0.004;
    targets.add("ep", t, t == 0, pred.data(), chunk_at(demo, t).data());
  }
  const GraspTargetSummary s = targets.summary();
  EXPECT_EQ(s.closings, 2);
  EXPECT_EQ(s.episodes, 1);
  // Leads 2..19 of each closing.
  EXPECT_EQ(s.same_step.predictions, 2 * (kH - 2));
  EXPECT_EQ(s.first_same_step.predictions, kH - 2);
  EXPECT_NEAR(s.first_same_step.bias_m[0], 0.02, 1e-12);
  EXPECT_NEAR(s.first_same_step.bias_m[2], -0.004, 1e-12);
  EXPECT_NEAR(s.first_same_step.sd_m[0], 0.0, 1e-9);
  EXPECT_NEAR(s.same_step.bias_m[0], 0.01, 1e-12);
  EXPECT_NEAR(s.same_step.sd_m[0], 0.01, 1e-9);  // half at 0, half at 20 mm
  EXPECT_NEAR(s.same_step.within_15mm, 0.5, 1e-12);
  EXPECT_NEAR(s.first_same_step.within_15mm, 0.0, 1e-12);
  EXPECT_NEAR(s.first_same_step.median_horizontal_m, 0.02, 1e-12);
  // The predictions close where the demonstration does, so both measures agree here. Only the
  // chunks whose last step is the closing's first (lead 19) end before the width is 5 mm down.
  EXPECT_EQ(s.predicted_close.predictions, s.same_step.predictions - 2);
  EXPECT_NEAR(s.first_predicted_close.bias_m[0], 0.02, 1e-12);
  EXPECT_EQ(s.from_start.predictions, 0) << "the start's chunk ends before the first closing";
  const auto j = s.to_json();
  EXPECT_EQ(j.at("closings"), 2);
  EXPECT_NEAR(j.at("first_same_step").at("bias_m")[0].get<double>(), 0.02, 1e-12);
}

TEST(GraspTargets, WherePredictionCloseIgnoresALateClosingButSameStepDoesNot) {
  const std::vector<double> demo = episode_actions(60, {30});
  GraspTargets targets(kH);
  // The sample 10 frames before the closing predicts the same grasp point, reached and closed 3
  // steps late: still on its way (20 mm short along x; the TCP stops one frame before it closes) at the demonstrated closing's step.
  const int t = 20;
  std::vector<double> target = chunk_at(demo, t), pred(kH * 10);
  for (int k = 0; k < kH; ++k) {
    const int late = std::max(0, k - 3);
    for (int d = 0; d < 10; ++d) pred[k * 10 + d] = target[late * 10 + d];
  }
  targets.add("ep", t, false, pred.data(), target.data());
  const GraspTargetSummary s = targets.summary();
  ASSERT_EQ(s.same_step.predictions, 1);
  EXPECT_NEAR(s.same_step.bias_m[0], -0.02, 1e-12);
  ASSERT_EQ(s.predicted_close.predictions, 1);
  EXPECT_NEAR(s.predicted_close.bias_m[0], 0.0, 1e-12);
  EXPECT_NEAR(s.predicted_close.bias_m[1], 0.0, 1e-12);
}

TEST(GraspTargets, AChunkThatNeverClosesCountsOnlyAtTheStep) {
  const std::vector<double> demo = episode_actions(60, {30});
  GraspTargets targets(kH);
  std::vector<double> target = chunk_at(demo, 20), pred = target;
  for (int k = 0; k < kH; ++k) pred[k * 10 + 9] = 0.05;  // stays open
  targets.add("ep", 20, false, pred.data(), target.data());
  const GraspTargetSummary s = targets.summary();
  EXPECT_EQ(s.same_step.predictions, 1);
  EXPECT_EQ(s.predicted_close.predictions, 0);
  EXPECT_EQ(s.first_predicted_close.predictions, 0);
}

TEST(GraspTargets, NoClosingIsFoundMidClosingOnOpeningOrAtLeadsZeroAndOne) {
  const std::vector<double> demo = episode_actions(60, {30});
  GraspTargets targets(kH);
  // Frames 29..31 see the closing at chunk steps 1, 0 and mid-way (the width already falling).
  for (int t : {29, 30, 31, 32, 36, 40}) targets.add("ep", t, false, chunk_at(demo, t).data(), chunk_at(demo, t).data());
  EXPECT_EQ(targets.summary().closings, 0);
  EXPECT_EQ(targets.summary().same_step.predictions, 0);
  // An empty summary is all zeros, not NaN.
  EXPECT_EQ(targets.summary().same_step.median_horizontal_m, 0.0);
}

TEST(GraspTargets, TheStartRowIsTheFirstSamplesPredictionOfTheFirstClosing) {
  const std::vector<double> demo = episode_actions(80, {12, 50});
  GraspTargets targets(kH);
  for (int t = 1; t < 80; ++t) {
    std::vector<double> pred = chunk_at(demo, t);
    if (t == 1)  // the reach from the ready pose aims 25 mm beside the object along y
      for (int k = 0; k < kH; ++k) pred[k * 10 + 1] += 0.025;
    targets.add("ep", t, t == 1, pred.data(), chunk_at(demo, t).data());
  }
  const GraspTargetSummary s = targets.summary();
  ASSERT_EQ(s.from_start.predictions, 1);
  EXPECT_NEAR(s.from_start.bias_m[1], 0.025, 1e-12);
  EXPECT_NEAR(s.from_start.within_15mm, 0.0, 1e-12);
  ASSERT_EQ(s.from_start_predicted_close.predictions, 1);
  EXPECT_NEAR(s.from_start_predicted_close.bias_m[1], 0.025, 1e-12);
  // Later samples of the same closing are on target.
  EXPECT_EQ(s.first_same_step.predictions, 12 - 1 - 1);  // leads 2..10 from frames 2..10, and the start's 11
  EXPECT_NEAR(s.first_same_step.bias_m[1], 0.025 / 10, 1e-12);
  // Leads 2..9 (frames 3..10) are on target; 10..11 hold the start's lead 11 and frame 2's 10.
  EXPECT_EQ(s.first_near.predictions, 8);
  EXPECT_NEAR(s.first_near.bias_m[1], 0.0, 1e-12);
  EXPECT_EQ(s.first_far.predictions, 2);
  EXPECT_NEAR(s.first_far.bias_m[1], 0.025 / 2, 1e-12);
}

TEST(GraspTargets, FingersPreShapedDuringAReachAreNoClosing) {
  // The expert narrows the fingers from 8 cm to the object's width plus a margin while it
  // reaches: the width falls while the TCP moves 1 cm a frame.
  std::vector<double> demo = episode_actions(60, {40});
  for (int f = 0; f < 10; ++f) demo[f * 10 + 9] = 0.08 - 0.003 * f;
  for (int f = 10; f < 40; ++f) demo[f * 10 + 9] = 0.05;
  GraspTargets targets(kH);
  for (int t = 0; t < 60; ++t) targets.add("ep", t, false, chunk_at(demo, t).data(), chunk_at(demo, t).data());
  const GraspTargetSummary s = targets.summary();
  EXPECT_EQ(s.closings, 1);
  EXPECT_EQ(s.same_step.predictions, kH - 2);
}

}  // namespace
}  // namespace histpol::trainers
