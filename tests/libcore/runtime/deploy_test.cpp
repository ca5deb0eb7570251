// The deploy runtime closed-loop on the simulator: inputs built as in training, the scripted
// expert through tracking / ensembling / safety, the watchdog, recording and the report.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>

#include "formats/store/store.hpp"
#include "formats/store/store_validate.hpp"
#include "libcore/base/error.hpp"
#include "libcore/dataset/rotation6d.hpp"
#include "libcore/runtime/deploy.hpp"
#include "libcore/runtime/scripted_policy.hpp"
#include "libcore/sim/renderer.hpp"
#include "tests/support/scratch.hpp"

namespace histpol::runtime {
namespace {
namespace fs = std::filesystem;

constexpr int kWidth = 160, kHeight = 120;

fs::path temp_dir(const std::string& name) { return test::scratch_dir("runtime_" + name); }

// Returns chunks that move the TCP by `drift_m` along x per step from the current pose (0: hold),
// and keeps every input it was given.
class ProbePolicy : public ChunkPolicy {
 public:
  ProbePolicy(PolicySpec spec, double drift_m = 0) : spec_(std::move(spec)), drift_m_(drift_m) {}
  const PolicySpec& spec() const override { return spec_; }
  void reset(uint64_t) override { samples.clear(); }
  std::vector<float> predict(const dataset::Sample& s) override {
    samples.push_back(s);
    std::vector<float> out;
    for (int h = 0; h < spec_.horizon; ++h) {
      double a[10];
      for (int k = 0; k < 10; ++k) a[k] = s.proprio[static_cast<size_t>(k)];
      spec_.normalization.denormalize_action(a);
      a[0] += drift_m_ * (h + 1);
      spec_.normalization.normalize_action(a);
      for (double v : a) out.push_back(static_cast<float>(v));
    }
    return out;
  }
  std::vector<dataset::Sample> samples;

 private:
  PolicySpec spec_;
  double drift_m_;
};

PolicySpec probe_spec(const std::string& task) {
  PolicySpec spec = expert_policy_spec(task, kWidth, kHeight, /*horizon=*/20);
  spec.policy = "probe";
  spec.points_per_object = 3;
  return spec;
}

DeployOptions quick(const std::string& task, int trials) {
  DeployOptions o;
  o.task = task;
  o.trials = trials;
  o.progress = false;
  return o;
}

TEST(Deploy, ScriptedExpertSucceedsThroughTheRuntimeAndReportsValidly) {
  ExpertChunkPolicy expert(expert_policy_spec("add_salt", kWidth, kHeight));
  DeployOptions o = quick("add_salt", 2);
  o.runtime.inference_every = 1;
  const DeployReport r = run_deploy(o, expert);
  EXPECT_EQ(r.metrics.trials, 2);
  EXPECT_DOUBLE_EQ(r.metrics.sr, 1.0);
  EXPECT_DOUBLE_EQ(r.metrics.da, 1.0);
  ASSERT_EQ(r.metrics.accumulated_sr.size(), 2u);
  ASSERT_EQ(r.trials.size(), 2u);
  EXPECT_EQ(r.trials[0].seed, kDefaultDeploySeed);
  EXPECT_EQ(r.trials[1].seed, kDefaultDeploySeed + 1);
  EXPECT_EQ(r.queries, r.steps);  // one prediction per step
  EXPECT_GT(r.policy_hz, 0);
  EXPECT_GT(r.tracker_hz, 0);
  EXPECT_EQ(r.lag_max, 0);  // sync
  EXPECT_EQ(r.safety.nan_holds + r.safety.watchdog_holds + r.safety.translation_limits + r.safety.rotation_limits, 0);
  EXPECT_EQ(r.rejected_chunks, 0);
  // The report survives a JSON round trip and a file.
  const nlohmann::json j = r.to_json();
  EXPECT_EQ(DeployReport::from_json(j).to_json(), j);
  const fs::path dir = temp_dir("report");
  write_report(dir / "r.json", r);
  EXPECT_EQ(read_report(dir / "r.json").to_json(), j);
  fs::remove_all(dir);
}

TEST(Deploy, AsyncTrackingLagsWithinTheBatchAndStillCompletes) {
  ExpertChunkPolicy expert(expert_policy_spec("add_salt", kWidth, kHeight));
  DeployOptions o = quick("add_salt", 1);
  o.runtime.inference_every = 1;
  o.runtime.tracking.mode = TrackingMode::kAsync;
  const DeployReport r = run_deploy(o, expert);
  EXPECT_DOUBLE_EQ(r.metrics.sr, 1.0);
  EXPECT_EQ(r.tracking, "async");
  EXPECT_LE(r.lag_max, 7);
  EXPECT_GE(r.lag_max, 6);
  EXPECT_NEAR(r.lag_mean, 3.5, 0.3);  // uniform over 0..7 once past the first batch
}

TEST(Deploy, InputsAreBuiltAsInTrainingWithPreloadedHistory) {
  for (bool preload : {true, false}) {
    PolicySpec spec_in = probe_spec("guess_easy");
    if (!preload)  // the toy is inside a closed box at the robot's start: only the boxes can be selected
      std::erase(spec_in.objects, std::string("toy"));
    ProbePolicy probe(spec_in);
    DeployOptions o = quick("guess_easy", 1);
    o.idle_stop_s = 1.0;  // the probe holds still: end soon
    o.runtime.preload = preload;
    const DeployReport r = run_deploy(o, probe);
    ASSERT_FALSE(probe.samples.empty());
    const int preload_frames = r.trials[0].preload_frames;
    ASSERT_GT(preload_frames, 50);
    const PolicySpec& spec = probe.spec();
    for (size_t q = 0; q < probe.samples.size(); ++q) {
      const dataset::Sample& s = probe.samples[q];
      SCOPED_TRACE("query " + std::to_string(q) + (preload ? " preload" : " no preload"));
      EXPECT_EQ(s.frame, preload_frames + 4 * static_cast<int64_t>(q));  // every 4 steps
      EXPECT_EQ(s.image.cols, spec.image_width);
      EXPECT_EQ(s.image.rows, spec.image_height);
      ASSERT_EQ(s.proprio.size(), 10u);
      // Sync tracking: the history is every frame before t, from the first pre-loaded frame.
      const int64_t t = preload ? s.frame : s.frame - preload_frames;
      EXPECT_EQ(s.history, std::max<int64_t>(1, t));
      EXPECT_EQ(s.drop, 0);
      ASSERT_EQ(s.num_objects, static_cast<int>(spec.objects.size()));
      ASSERT_EQ(s.points_per_object, 3);
      ASSERT_EQ(s.tracks.size(), static_cast<size_t>(s.num_objects) * 3 * s.history * 3);
      ASSERT_EQ(s.track_position.size(), static_cast<size_t>(s.num_objects) * 3 * 3);
      for (int track = 0; track < s.num_objects * 3; ++track)  // displacement from frame 0
        for (int c = 0; c < 3; ++c) EXPECT_EQ(s.tracks[static_cast<size_t>(track) * s.history * 3 + c], 0.0f);
    }
    // Proprioception: the normalised pose_to_action of the first robot frame's TCP (the ready pose).
    auto a = dataset::pose_to_action(pose7_to_matrix(sim::to_pose7(sim::ready_tcp_pose())), 0.08);
    spec.normalization.normalize_action(a.data());
    for (int k = 0; k < 10; ++k) EXPECT_NEAR(probe.samples[0].proprio[static_cast<size_t>(k)], a[k], 1e-5);
  }
}

TEST(Deploy, MarkovianAndEndEffectorPoliciesGetTheirInputs) {
  PolicySpec markov = probe_spec("add_salt");
  markov.uses_tracks = false;
  PolicySpec ee = probe_spec("add_salt");
  ee.tracker.kind = perception::TrackerKind::kEndEffector;
  ee.objects = {"end_effector"};
  for (const PolicySpec& spec : {markov, ee}) {
    ProbePolicy probe(spec);
    DeployOptions o = quick("add_salt", 1);
    o.idle_stop_s = 0.5;
    const DeployReport r = run_deploy(o, probe);
    ASSERT_FALSE(probe.samples.empty());
    const dataset::Sample& s = probe.samples.back();
    if (!spec.uses_tracks) {
      EXPECT_EQ(s.num_objects, 0);
      EXPECT_TRUE(s.tracks.empty());
      EXPECT_EQ(r.tracker_hz, 0);
    } else {
      EXPECT_EQ(s.num_objects, 1);
      EXPECT_EQ(s.points_per_object, 5);  // TrackerOptions::ee_points_tcp
      EXPECT_EQ(s.history, s.frame);
      EXPECT_GT(r.tracker_hz, 0);
    }
  }
}

TEST(Deploy, WithoutPreloadAnObjectHiddenAtTheStartIsAClearError) {
  ProbePolicy probe(probe_spec("guess_easy"));
  DeployOptions o = quick("guess_easy", 1);
  o.runtime.preload = false;
  try {
    run_deploy(o, probe);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'toy'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--preload"), std::string::npos) << e.what();
  }
}

TEST(Deploy, WatchdogHoldsTheArmWhenObservationsStop) {
  ProbePolicy probe(probe_spec("add_salt"), /*drift_m=*/0.005);
  DeployRuntime rt(probe, {});
  sim::SimOptions so;
  so.task = "add_salt";
  so.width = kWidth;
  so.height = kHeight;
  sim::SimEnv env(so);
  env.reset(5);
  rt.reset(5, env);
  std::vector<sim::Action> sent;
  for (int step = 0; step < 30; ++step) {
    sim::Observation obs = env.observe();
    if (step >= 10 && step < 20) obs.cameras.clear();  // the camera stops for 1 s
    sent.push_back(rt.act(obs));
    env.step(sent.back());
  }
  const RuntimeStats st = rt.finish_trial();
  // Last observation at 0.9 s; the timeout (0.5 s) passes at step 15 (1.5 s): steps 15..19 hold.
  EXPECT_EQ(st.safety.watchdog_holds, 5);
  for (int step = 15; step < 20; ++step) {
    EXPECT_TRUE(sent[static_cast<size_t>(step)].tcp.isApprox(sent[14].tcp, 0)) << step;
    EXPECT_EQ(sent[static_cast<size_t>(step)].gripper_width_m, sent[14].gripper_width_m);
  }
  // Before the hold, the last chunk kept the arm drifting; after, the policy drives it again.
  EXPECT_GT(sent[14].tcp.translation().x(), sent[10].tcp.translation().x() + 0.015);
  EXPECT_GT(sent[25].tcp.translation().x(), sent[19].tcp.translation().x() + 0.01);
  EXPECT_EQ(st.tracker.missing_frames, 10);
  EXPECT_EQ(st.queries, 6);  // steps 0, 4, 8, 20, 24, 28 (12 and 16 had no observation)
}

TEST(Deploy, OracleTracksFollowTheToyIntoItsBox) {
  // guess_easy: during the pre-load the hand carries the toy into a box and closes it.
  PolicySpec spec = probe_spec("guess_easy");
  spec.oracle_tracks = true;
  ProbePolicy probe(spec);
  DeployOptions o = quick("guess_easy", 1);
  o.idle_stop_s = 1.0;
  const DeployReport r = run_deploy(o, probe);
  ASSERT_FALSE(probe.samples.empty());
  const dataset::Sample& s = probe.samples.front();  // the robot's first step: the whole pre-load
  const auto objects = probe.spec().objects;
  const int toy = static_cast<int>(std::find(objects.begin(), objects.end(), "toy") - objects.begin());
  ASSERT_LT(toy, s.num_objects);
  const double range = spec.normalization.rel_track_range[0];
  for (int n = 0; n < s.num_objects; ++n)
    for (int k = 0; k < s.points_per_object; ++k) {
      const size_t track = static_cast<size_t>(n * s.points_per_object + k);
      const size_t last = (track * s.history + static_cast<size_t>(s.history - 1)) * 3;
      const double dx = s.tracks[last] * range, dy = s.tracks[last + 1] * spec.normalization.rel_track_range[1];
      if (objects[static_cast<size_t>(n)] == "toy") {
        EXPECT_GT(std::hypot(dx, dy), 0.1) << "the toy's oracle track reaches the box";
        EXPECT_EQ(s.track_visible[track * s.history + static_cast<size_t>(s.history - 1)], 0) << "inside the closed box";
      } else if (objects[static_cast<size_t>(n)].rfind("box_", 0) == 0) {
        EXPECT_LT(std::hypot(dx, dy), 1e-4) << "the boxes stand still";
      }
    }
  EXPECT_EQ(r.trials[0].lag_max, 0);
  EXPECT_GT(r.tracker_hz, 0);
}

TEST(Deploy, TrialTimeLimitComesFromTheDemonstrations) {
  PolicySpec spec = probe_spec("add_salt");
  spec.uses_tracks = false;
  EXPECT_DOUBLE_EQ(trial_time_limit_s(0, spec), 150.0);  // no demonstrations known
  spec.demo_robot_s_max = 3.0;
  EXPECT_DOUBLE_EQ(trial_time_limit_s(0, spec), 10.0);   // never below 10 s
  spec.demo_robot_s_max = 6.5;
  EXPECT_DOUBLE_EQ(trial_time_limit_s(0, spec), 13.0);
  EXPECT_DOUBLE_EQ(trial_time_limit_s(4.0, spec), 4.0);  // an explicit limit wins
  // A policy that keeps moving (never idle) is stopped at the derived limit: 13 s = 130 steps.
  ProbePolicy probe(spec, /*drift_m=*/0.0005);
  DeployOptions o = quick("add_salt", 1);
  o.idle_stop_s = 0;
  const DeployReport r = run_deploy(o, probe);
  EXPECT_DOUBLE_EQ(r.max_episode_s, 13.0);
  EXPECT_EQ(r.steps, 130);
  EXPECT_EQ(DeployReport::from_json(r.to_json()).max_episode_s, 13.0);
  o.max_episode_s = -1;
  EXPECT_THROW(run_deploy(o, probe), Error);
}

TEST(Deploy, TheGraspAssistIsReportedAndANegativeOneRefused) {
  ProbePolicy probe(probe_spec("add_salt"));
  DeployOptions o = quick("add_salt", 1);
  o.max_episode_s = 1.0;
  o.grasp_assist_m = 0.02;
  const DeployReport r = run_deploy(o, probe);
  EXPECT_DOUBLE_EQ(r.grasp_assist_m, 0.02);
  EXPECT_NE(format_table({r}).find("[grasp assist 20 mm]"), std::string::npos);
  o.grasp_assist_m = -0.01;
  EXPECT_THROW(run_deploy(o, probe), Error);
}

// Under --slip-probability the world squeezes objects out of the fingers; the report and its
// table rows say so, and a probability outside [0, 1] is refused. The scripted expert takes a
// slipped object again, so at 0.5 its closings include empty ones and every toy is taken.
TEST(Deploy, SlipsAreReportedAndTheExpertTakesASlippedToyAgain) {
  DeployOptions o = quick("swap_hard", 3);
  o.slip_probability = 0.5;
  o.seed = 0;
  o.runtime.inference_every = 1;
  ExpertChunkPolicy expert(expert_policy_spec("swap_hard", kWidth, kHeight));
  const DeployReport r = run_deploy(o, expert);
  EXPECT_DOUBLE_EQ(r.slip_probability, 0.5);
  EXPECT_DOUBLE_EQ(DeployReport::from_json(r.to_json()).slip_probability, 0.5);
  EXPECT_NE(format_table({r}).find("[slip 0.5]"), std::string::npos) << format_table({r});
  int empty = 0, grasped = 0;
  for (const TrialReport& t : r.trials)
    for (const auto& g : t.grasp_attempts) (g.grasped ? grasped : empty) += 1;
  EXPECT_GT(empty, 0);
  EXPECT_GE(grasped, 9);
  o.slip_probability = 1.5;
  EXPECT_THROW(run_deploy(o, expert), Error);
}

TEST(Deploy, RecordWritesEveryRolloutAsAValidStoreEpisode) {
  const fs::path store_dir = temp_dir("record");
  ProbePolicy probe(probe_spec("add_salt"));
  DeployOptions o = quick("add_salt", 2);
  o.idle_stop_s = 0.5;
  o.record = store_dir;
  o.seed = 77;
  const DeployReport r = run_deploy(o, probe);
  const store::Store st = store::Store::open(store_dir);
  ASSERT_EQ(st.episode_names(), (std::vector<std::string>{"rollout_77", "rollout_78"}));
  const store::Episode ep = st.episode("rollout_77");
  EXPECT_EQ(ep.num_frames(), r.trials[0].frames - 1);  // every observed frame (not the state after the last step)
  EXPECT_EQ(ep.meta().task, "add_salt");
  EXPECT_EQ(ep.color(ep.meta().cameras[0].serial, 0).cols, kWidth);
  ASSERT_TRUE(ep.has_gripper_command()) << "the policy's commands are kept beside the measured widths";
  for (int64_t i = 0; i < ep.num_frames(); ++i) EXPECT_TRUE(std::isfinite(ep.gripper_command_m(i)));
  store::ValidateOptions vo;
  EXPECT_TRUE(store::validate_store(store_dir, vo).ok());
  fs::remove_all(store_dir);
}

// --depth-noise gives the rollouts the artefacts of `sim record --depth-noise`: holes and noise in
// the depth the tracker reads, the same on every run of a seed, and the report says so.
TEST(Deploy, DepthNoiseReachesTheCameraAndIsReported) {
  const auto first_depth = [](bool noise, const std::string& name) {
    const fs::path store_dir = temp_dir(name);
    ProbePolicy probe(probe_spec("add_salt"));
    DeployOptions o = quick("add_salt", 1);
    o.max_episode_s = 0.5;
    o.record = store_dir;
    o.seed = 91;
    o.depth_noise = noise;
    const DeployReport r = run_deploy(o, probe);
    EXPECT_EQ(r.depth_noise, noise);
    EXPECT_EQ(DeployReport::from_json(r.to_json()).depth_noise, noise);
    const store::Episode ep = store::Store::open(store_dir).episode("rollout_91");
    cv::Mat depth = ep.depth(ep.meta().cameras[0].serial, 0).clone();
    fs::remove_all(store_dir);
    return depth;
  };
  const cv::Mat clean = first_depth(false, "depth_clean"), noisy = first_depth(true, "depth_noisy"),
                again = first_depth(true, "depth_noisy_again");
  const int holes_clean = clean.rows * clean.cols - cv::countNonZero(clean);
  const int holes_noisy = noisy.rows * noisy.cols - cv::countNonZero(noisy);
  EXPECT_GT(holes_noisy, holes_clean + 50) << "edges and dark surfaces lose their depth";
  EXPECT_GT(cv::countNonZero(clean != noisy), clean.rows * clean.cols / 4) << "axial noise changes most pixels";
  EXPECT_EQ(cv::countNonZero(noisy != again), 0) << "seeded per trial and frame, as recordings are";
}

// A policy reading a wrist camera gets the simulator's wrist view in every query; one naming
// another wrist camera is refused before any trial runs.
TEST(Deploy, AWristCameraPolicyGetsTheWristViewAndAnUnknownOneIsRefused) {
  PolicySpec spec = probe_spec("add_salt");
  spec.wrist_camera_serial = sim::default_wrist_camera().serial;
  ProbePolicy probe(spec, 0.004);
  DeployOptions o = quick("add_salt", 1);
  o.max_episode_s = 1.5;
  run_deploy(o, probe);
  ASSERT_GE(probe.samples.size(), 2u);
  for (const dataset::Sample& s : probe.samples) {
    ASSERT_EQ(s.wrist_image.size(), s.image.size());
    EXPECT_GT(cv::norm(s.wrist_image, s.image, cv::NORM_L1), 0);
  }
  EXPECT_GT(cv::norm(probe.samples.front().wrist_image, probe.samples.back().wrist_image, cv::NORM_L1), 0)
      << "the view moves with the hand";
  spec.wrist_camera_serial = "000000000000";
  ProbePolicy other(spec);
  try {
    run_deploy(o, other);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("wrist camera '000000000000'"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(other.samples.empty()) << "refused before the first trial";
}

}  // namespace
}  // namespace histpol::runtime
