// histpol evaluate: the open-loop errors agree with the policy's own training loss and with
// errors computed by hand in metres, and a dataset the bundle was not trained like is refused.
#include "trainers/src/evaluate.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>

#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/dataset/dataset.hpp"
#include "libcore/policy/act_policy.hpp"
#include "libcore/policy/bundle.hpp"
#include "tests/trainers/train_fixture.hpp"
#include "trainers/src/train.hpp"

namespace histpol::trainers {
namespace {
namespace fs = std::filesystem;

const fs::path& bundle() { return test::tiny_export().bundle; }

EvaluateOptions options() {
  EvaluateOptions o;
  o.bundle = bundle();
  o.dataset = test::tiny_dataset();
  o.threads = 1;
  o.batch_size = 5;  // not a divisor of the sample count: the last batch is partial
  o.progress = false;
  return o;
}

// What the by-hand checks need: the tiny dataset, its bundle, gradients off and the samples
// exactly as the evaluator draws them (no augmentation).
struct ByHand {
  dataset::TrackDataset ds = dataset::TrackDataset::open(test::tiny_dataset());
  policy::Bundle b = policy::load_bundle(bundle());
  ag::NoGradGuard no_grad;
  std::mt19937_64 rng{0};
  dataset::Sample sample(dataset::Split split, int64_t index) {
    dataset::AugmentOptions none;
    none.random_drop = false;
    return ds.sample(split, index, rng, none);
  }
};

TEST(Evaluate, NormalisedErrorIsThePolicysL1LossAndMetresMatchByHand) {
  const EvaluateResult r = evaluate_offline(options());
  ByHand by_hand;
  const dataset::TrackDataset& ds = by_hand.ds;
  const policy::Bundle& b = by_hand.b;
  const int64_t n = ds.size(dataset::Split::kVal);
  ASSERT_GT(n, 5);
  EXPECT_EQ(r.samples, n);
  EXPECT_EQ(r.split, "val");
  EXPECT_EQ(r.policy, "hist-act");
  ASSERT_EQ(r.xyz_m_by_step.size(), static_cast<size_t>(ds.horizon()));

  // The policy's loss on one sample at a time, and the position error of the executed (first)
  // action by hand, against the evaluator's batched numbers.
  double loss = 0, first_xyz = 0;
  for (int64_t i = 0; i < n; ++i) {
    const dataset::Sample s = by_hand.sample(dataset::Split::kVal, i);
    const policy::Batch batch = policy::collate({s}, b.config, true);
    loss += b.model->loss(batch).item() / static_cast<double>(n);
    const ag::Tensor pred = b.model->predict(batch, 0);
    double p[10], t[10];
    for (int c = 0; c < 10; ++c) p[c] = pred.data<float>()[c], t[c] = s.actions[static_cast<size_t>(c)];
    b.normalization.denormalize_action(p);
    b.normalization.denormalize_action(t);
    first_xyz += std::hypot(p[0] - t[0], p[1] - t[1], p[2] - t[2]) / static_cast<double>(n);
  }
  EXPECT_NEAR(r.all.l1_normalised, loss, 1e-5);
  EXPECT_NEAR(r.first_step.xyz_m, first_xyz, 1e-6);
  EXPECT_GT(r.all.xyz_m, 0.0);
  EXPECT_GE(r.all.rotation_deg, 0.0);
  EXPECT_LT(r.all.rotation_deg, 180.0);
  // The chunk-step errors average to the overall one (every sample has every step).
  double mean_by_step = 0;
  for (double e : r.xyz_m_by_step) mean_by_step += e / static_cast<double>(r.xyz_m_by_step.size());
  EXPECT_NEAR(mean_by_step, r.all.xyz_m, 1e-9);
  EXPECT_NEAR(r.xyz_m_by_step[0], r.first_step.xyz_m, 1e-12);
  // One start sample per validation episode.
  EXPECT_EQ(r.episodes, 1);
  EXPECT_GT(r.episode_start.xyz_m, 0.0);
  const auto j = r.to_json();
  EXPECT_EQ(j.at("samples"), n);
  EXPECT_NEAR(j.at("all").at("xyz_m").get<double>(), r.all.xyz_m, 1e-12);
}

TEST(Evaluate, GraspTargetsAreThoseOfThePredictionsInPhysicalUnits) {
  // The training split's episodes close the gripper; the evaluator's grasp targets must be what
  // GraspTargets makes of each sample's de-normalised predicted and demonstrated chunks.
  EvaluateOptions o = options();
  o.split = "train";
  const EvaluateResult r = evaluate_offline(o);
  ByHand by_hand;
  const dataset::TrackDataset& ds = by_hand.ds;
  const policy::Bundle& b = by_hand.b;
  const int H = ds.horizon();
  GraspTargets targets(H);
  std::map<std::string, int64_t> start_frame;  // each episode's first sample
  for (const auto& e : ds.config().at("episodes"))
    start_frame[e.at("name").get<std::string>()] = std::max<int64_t>(1, e.at("robot_start_index").get<int64_t>());
  for (int64_t i = 0; i < ds.size(dataset::Split::kTrain); ++i) {
    const dataset::Sample s = by_hand.sample(dataset::Split::kTrain, i);
    const ag::Tensor pred = b.model->predict(policy::collate({s}, b.config, true), 0);
    std::vector<double> p(static_cast<size_t>(H) * 10), t(p.size());
    for (size_t c = 0; c < p.size(); ++c) p[c] = pred.data<float>()[c], t[c] = s.actions[c];
    for (int k = 0; k < H; ++k) b.normalization.denormalize_action(p.data() + k * 10), b.normalization.denormalize_action(t.data() + k * 10);
    targets.add(s.episode, s.frame, s.frame == start_frame.at(s.episode), p.data(), t.data());
  }
  const GraspTargetSummary want = targets.summary();
  EXPECT_GT(want.closings, 0);
  EXPECT_EQ(r.grasp_targets.from_start.predictions, want.from_start.predictions);
  EXPECT_EQ(r.grasp_targets.closings, want.closings);
  EXPECT_EQ(r.grasp_targets.same_step.predictions, want.same_step.predictions);
  EXPECT_EQ(r.grasp_targets.predicted_close.predictions, want.predicted_close.predictions);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(r.grasp_targets.same_step.bias_m[a], want.same_step.bias_m[a], 1e-6);
    EXPECT_NEAR(r.grasp_targets.first_same_step.sd_m[a], want.first_same_step.sd_m[a], 1e-6);
    EXPECT_NEAR(r.grasp_targets.from_start.bias_m[a], want.from_start.bias_m[a], 1e-6);
  }
  EXPECT_EQ(r.to_json().at("grasp_targets").at("closings"), want.closings);
}

TEST(Evaluate, SubsamplingAndTheTrainingSplit) {
  EvaluateOptions o = options();
  o.split = "train";
  o.max_samples = 7;
  const EvaluateResult r = evaluate_offline(o);
  EXPECT_EQ(r.samples, 7);
  EXPECT_EQ(r.split, "train");
  EXPECT_GE(r.episodes, 1);
}

std::string evaluate_error(const EvaluateOptions& o) {
  try {
    evaluate_offline(o);
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

TEST(Evaluate, LagRemovesTheNewestTrackFramesOfEverySample) {
  // With --lag L the loss is the policy's loss on samples whose newest L track frames are gone
  // (at least 1 frame kept), and it differs from the fresh-track loss: the tracks reach the policy.
  EvaluateOptions o = options();
  o.lag = 6;
  const EvaluateResult lagged = evaluate_offline(o);
  EXPECT_EQ(lagged.lag, 6);
  EXPECT_EQ(lagged.to_json().at("lag"), 6);
  ByHand by_hand;
  const dataset::TrackDataset& ds = by_hand.ds;
  const policy::Bundle& b = by_hand.b;
  const int64_t n = ds.size(dataset::Split::kVal);
  double loss = 0;
  for (int64_t i = 0; i < n; ++i) {
    const dataset::Sample fresh = by_hand.sample(dataset::Split::kVal, i);
    const dataset::Sample s = ds.sample_at(fresh.episode, fresh.frame, 6);
    EXPECT_EQ(s.history, std::max<int64_t>(1, fresh.history - 6));
    loss += b.model->loss(policy::collate({s}, b.config, true)).item() / static_cast<double>(n);
  }
  EXPECT_NEAR(lagged.all.l1_normalised, loss, 1e-5);
  EXPECT_NE(lagged.all.l1_normalised, evaluate_offline(options()).all.l1_normalised);

  o.lag = -1;
  EXPECT_NE(evaluate_error(o).find("negative lag"), std::string::npos);
}

TEST(Evaluate, DenoiseNeedsADiffusionPolicy) {
  EvaluateOptions o = options();
  o.denoise = true;
  const std::string e = evaluate_error(o);
  EXPECT_NE(e.find("--denoise probes a diffusion head, and 'hist-act' has none"), std::string::npos) << e;
}

TEST(Evaluate, AnchorsCountTheChoicesBehindAnAnchoredHistActsPredictions) {
  // A tiny HistACT with object anchors (the dataset's one object: the end effector's point).
  const fs::path anchored = test::train_and_export_tiny("evaluate_anchored", {{"act_object_anchors", true}}, 6).bundle;

  EvaluateOptions o = options();
  o.bundle = anchored;
  o.anchors_png = test::scratch_path("evaluate_anchors.png");
  const EvaluateResult r = evaluate_offline(o);
  ASSERT_EQ(r.anchors.choices.size(), 2u);  // the object, then none
  // By hand: every sample's weights from the policy, counted as the probe counts them.
  ByHand by_hand;
  by_hand.b = policy::load_bundle(anchored);
  const auto& act = dynamic_cast<const policy::ActPolicy&>(*by_hand.b.model);
  const int H = by_hand.ds.horizon();
  AnchorProbe want(by_hand.b.objects, H);
  for (int64_t i = 0; i < by_hand.ds.size(dataset::Split::kVal); ++i) {
    const dataset::Sample s = by_hand.sample(dataset::Split::kVal, i);
    const policy::Batch batch = policy::collate({s}, by_hand.b.config, true);
    const ag::Tensor w = act.anchor_weights(batch);
    ASSERT_EQ(w.shape(), (ag::Shape{1, H, 2}));
    std::vector<double> target(s.actions.begin(), s.actions.end());
    for (int k = 0; k < H; ++k) by_hand.b.normalization.denormalize_action(target.data() + k * 10);
    const float* p = batch.object_position.data<float>();
    want.add(s.episode, s.frame, w.data<float>(), target.data(), {by_hand.b.normalization.denormalize_position({p[0], p[1], p[2]})});
  }
  const AnchorChoiceSummary w = want.summary();
  EXPECT_EQ(r.anchors.total, r.samples * H);
  EXPECT_EQ(r.anchors.steps, w.steps);
  EXPECT_NEAR(r.anchors.agreement, w.agreement, 1e-12);
  for (size_t d = 0; d < w.choices.size(); ++d) EXPECT_NEAR(r.anchors.weight_on_demonstrated[d], w.weight_on_demonstrated[d], 1e-5);
  EXPECT_TRUE(fs::exists(o.anchors_png));
  EXPECT_EQ(r.to_json().at("anchors").at("steps"), r.anchors.total);
  EXPECT_TRUE(evaluate_offline(options()).to_json().at("anchors").is_null());

  // A bundle without anchors, and a PNG in a directory that does not exist, are refused up front.
  o.bundle = bundle();
  std::string e = evaluate_error(o);
  EXPECT_NE(e.find("--anchors probes HistACT's object anchors, and this 'hist-act' bundle has none"), std::string::npos) << e;
  o.bundle = anchored;
  o.anchors_png = test::scratch_path("no_such_dir") / "a.png";
  e = evaluate_error(o);
  EXPECT_NE(e.find("does not exist"), std::string::npos) << e;
}

TEST(Evaluate, RefusesADatasetNormalisedDifferently) {
  // A copy of the dataset whose workspace box differs from the bundle's.
  const fs::path copy = test::scratch_path("evaluate_other_ds");
  fs::copy(test::tiny_dataset(), copy, fs::copy_options::recursive);
  auto config = nlohmann::json::parse(read_file(copy / "dataset.json"));
  config["normalization"]["trans_min"][0] = config["normalization"]["trans_min"][0].get<double>() - 0.1;
  write_file_atomic(copy / "dataset.json", config.dump());
  EvaluateOptions o = options();
  o.dataset = copy;
  const std::string e = evaluate_error(o);
  EXPECT_NE(e.find("normalisation differs"), std::string::npos) << e;
  EXPECT_NE(e.find("dataset.json"), std::string::npos) << e;

  o = options();
  o.split = "test";
  EXPECT_NE(evaluate_error(o).find("unknown split 'test'"), std::string::npos);
}

}  // namespace
}  // namespace histpol::trainers
