// histpol export: a bundle loads bit-identically, and a mismatched, truncated or corrupt one is
// refused with an error that says what is wrong.
#include "libcore/policy/bundle.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "formats/safetensors/safetensors.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/dataset/dataset.hpp"
#include "libcore/nn/state_dict.hpp"
#include "libcore/perception/track_stage.hpp"
#include "libcore/runtime/bundle_policy.hpp"
#include "tests/trainers/train_fixture.hpp"
#include "trainers/src/export_checkpoint.hpp"
#include "trainers/src/train.hpp"

namespace histpol::policy {
namespace {
namespace fs = std::filesystem;

const test::TinyExport& exported() { return test::tiny_export(); }

std::string load_error(const fs::path& bundle) {
  try {
    load_bundle(bundle);
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

fs::path copy_bundle(const std::string& name) {
  const fs::path dir = test::scratch_path(name);
  fs::copy(exported().bundle, dir, fs::copy_options::recursive);
  return dir;
}

TEST(Export, LoadIsBitIdentical) {
  const Bundle b = load_bundle(exported().bundle);
  // Same tensors as the run's final weights...
  const auto run = safetensors::File::read(exported().run / "model.safetensors");
  const auto bundle = safetensors::File::read(exported().bundle / "model.safetensors");
  ASSERT_EQ(run.tensors().size(), bundle.tensors().size());
  for (const auto& t : run.tensors()) {
    const auto& u = bundle.at(t.name);
    ASSERT_EQ(t.nbytes, u.nbytes) << t.name;
    EXPECT_EQ(std::memcmp(t.data, u.data, t.nbytes), 0) << t.name;
  }
  // ... and the same predictions as a model built from the run.
  std::unique_ptr<Policy> model = make_policy(b.config);
  nn::load_safetensors(*model, exported().run / "model.safetensors");
  model->eval();
  const auto ds = dataset::TrackDataset::open(test::tiny_dataset());
  std::mt19937_64 rng(0);
  const Batch batch = collate({ds.sample(dataset::Split::kVal, 0, rng)}, b.config, false);
  EXPECT_EQ(b.model->predict(batch, 0).to_vector(), model->predict(batch, 0).to_vector());
  // What the runtime needs is all there.
  EXPECT_EQ(b.config.policy, "hist-act");
  EXPECT_NEAR(b.control_hz, 10.0, 1e-9);
  EXPECT_EQ(b.objects, std::vector<std::string>{"end_effector"});
  EXPECT_EQ(b.camera.serial, "750612070851");
  EXPECT_TRUE((b.workspace_min.array() < b.workspace_max.array()).all());
  EXPECT_EQ(b.tracker.kind, perception::TrackerKind::kEndEffector);
  // The longest robot phase among the dataset's episodes (deploy's default time limit).
  double longest = 0;
  const nlohmann::json dataset_json = nlohmann::json::parse(read_file(test::tiny_dataset() / "dataset.json"));
  for (const auto& e : dataset_json.at("episodes"))
    longest = std::max(longest, (e.at("frames").get<double>() - e.at("robot_start_index").get<double>()) / b.control_hz);
  EXPECT_GT(longest, 0);
  EXPECT_NEAR(b.demo_robot_s_max, longest, 1e-9);
}

TEST(Export, CorruptWeightsAreRefused) {
  const fs::path flipped = copy_bundle("flipped");
  {
    std::fstream f(flipped / "model.safetensors", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(-100, std::ios::end);
    f.put('\x7f');
  }
  EXPECT_NE(load_error(flipped).find("CRC-32"), std::string::npos) << load_error(flipped);
  const fs::path truncated = copy_bundle("truncated");
  fs::resize_file(truncated / "model.safetensors", fs::file_size(truncated / "model.safetensors") - 16);
  EXPECT_NE(load_error(truncated).find("truncated"), std::string::npos) << load_error(truncated);
  const fs::path missing = copy_bundle("missing");
  fs::remove(missing / "model.safetensors");
  EXPECT_NE(load_error(missing).find("lacks its weights"), std::string::npos) << load_error(missing);
}

TEST(Export, MismatchedManifestsAreRefused) {
  auto edit = [](const std::string& name, const std::function<void(nlohmann::json&)>& change) {
    const fs::path dir = copy_bundle(name);
    nlohmann::json m = nlohmann::json::parse(read_file(dir / "bundle.json"));
    change(m);
    write_file_atomic(dir / "bundle.json", m.dump());
    return load_error(dir);
  };
  EXPECT_NE(edit("version", [](auto& m) { m["format_version"] = 2; }).find("format version 2"), std::string::npos);
  EXPECT_NE(edit("format", [](auto& m) { m["format"] = "zip"; }).find("not a histpol policy bundle"), std::string::npos);
  // Another architecture than the weights: the strict load names the mis-shaped tensor.
  const std::string arch = edit("arch", [](auto& m) { m["policy"]["d_model"] = 32; });
  EXPECT_NE(arch.find("but the file has"), std::string::npos) << arch;
  EXPECT_NE(edit("camera", [](auto& m) { m["camera"]["K"] = {1, 2}; }).find("camera.K"), std::string::npos);
  EXPECT_NE(edit("objects", [](auto& m) { m["tracker"]["objects"] = {"a", "b"}; }).find("track shape"), std::string::npos);
  EXPECT_NE(edit("nokey", [](auto& m) { m.erase("camera"); }).find("malformed bundle manifest"), std::string::npos);
  const fs::path garbage = copy_bundle("garbage");
  write_file_atomic(garbage / "bundle.json", std::string("{\"format\": "));
  EXPECT_NE(load_error(garbage).find("invalid JSON"), std::string::npos);
}

TEST(Export, UnfinishedRunsCannotBeExported) {
  trainers::TrainOptions o;
  o.dataset = test::tiny_dataset();
  o.out = test::scratch_path("unfinished");
  o.progress = false;
  o.policy_overrides = test::tiny_policy();
  o.train.steps = 20;
  o.train.batch_size = 2;
  o.train.checkpoint_every = 5;
  o.stop_after = 5;
  trainers::run_training(o);
  try {
    export_bundle({o.out, test::scratch_path("unfinished_bundle")});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not finished"), std::string::npos);
  }
}

// A checkpoint's weights bundle exactly as the finished run's would: the parameters for HistACT,
// the EMA for a diffusion policy. Then an unfinished run can be exported from its checkpoint.
TEST(Export, TheLastCheckpointExportsTheFinishedRunsWeights) {
  auto tensors_equal = [](const fs::path& a, const fs::path& b) {
    const auto fa = safetensors::File::read(a), fb = safetensors::File::read(b);
    if (fa.tensors().size() != fb.tensors().size()) return false;
    for (const auto& t : fa.tensors())
      if (t.nbytes != fb.at(t.name).nbytes || std::memcmp(t.data, fb.at(t.name).data, t.nbytes) != 0) return false;
    return true;
  };
  // HistACT: the tiny export's run ends with a checkpoint at its last step.
  const fs::path act = test::scratch_path("ckpt_act_bundle");
  const trainers::CheckpointExport a = trainers::export_checkpoint({exported().run, act});
  EXPECT_EQ(a.step, 12);
  EXPECT_TRUE(tensors_equal(act / "model.safetensors", exported().bundle / "model.safetensors"));
  // HistDP: the EMA, not the raw parameters.
  trainers::TrainOptions o;
  o.dataset = test::tiny_dataset();
  o.out = test::scratch_path("ckpt_dp_run");
  o.progress = false;
  o.policy = "hist-dp";
  o.policy_overrides = test::tiny_policy();
  o.policy_overrides["diffusion_hidden"] = 32;
  o.policy_overrides["diffusion_inference_steps"] = 4;
  o.train.steps = 8;
  o.train.batch_size = 2;
  trainers::run_training(o);
  const fs::path finished = test::scratch_path("ckpt_dp_finished"), from_checkpoint = test::scratch_path("ckpt_dp_bundle");
  export_bundle({o.out, finished});
  EXPECT_EQ(trainers::export_checkpoint({o.out, from_checkpoint}).step, 8);
  EXPECT_TRUE(tensors_equal(from_checkpoint / "model.safetensors", finished / "model.safetensors"));
  // The temporary weights beside the bundle are gone.
  EXPECT_FALSE(fs::exists(fs::path(from_checkpoint.string() + ".checkpoint-weights.safetensors")));
  // An unfinished run: its bundle says how far it had trained.
  o.out = test::scratch_path("ckpt_dp_unfinished");
  o.train.steps = 20;
  o.train.checkpoint_every = 5;
  o.stop_after = 5;
  trainers::run_training(o);
  const fs::path partial = test::scratch_path("ckpt_dp_partial");
  EXPECT_EQ(trainers::export_checkpoint({o.out, partial}).step, 5);
  const nlohmann::json m = nlohmann::json::parse(read_file(partial / "bundle.json"));
  EXPECT_EQ(m.at("provenance").at("trained_steps"), 5);
  EXPECT_EQ(m.at("provenance").at("steps"), 20);
  EXPECT_NO_THROW(load_bundle(partial));
  // No checkpoint, no export.
  EXPECT_THROW(trainers::export_checkpoint({test::scratch_path("ckpt_none"), test::scratch_path("ckpt_none_bundle")}), Error);
}

}  // namespace
}  // namespace histpol::policy

namespace histpol::runtime {
namespace {
namespace fs = std::filesystem;

// The deploy runtime's view of a bundle: the manifest as its PolicySpec, and predictions through
// the streaming track encoder equal to the network's own full-history forward pass.
TEST(BundlePolicy, SpecAndStreamingPredictionsMatchTheBundle) {
  const fs::path dir = test::tiny_export().bundle;
  const std::unique_ptr<ChunkPolicy> deployed = load_bundle_policy(dir);
  const PolicySpec& spec = deployed->spec();
  const policy::Bundle b = policy::load_bundle(dir);
  EXPECT_EQ(spec.policy, "hist-act");
  EXPECT_EQ(spec.horizon, b.config.horizon);
  EXPECT_EQ(spec.objects, b.objects);
  EXPECT_EQ(spec.image_width, 32);
  EXPECT_EQ(spec.camera_serial, "750612070851");
  EXPECT_TRUE(spec.uses_tracks);
  EXPECT_TRUE((spec.safety.workspace_min.array() >= b.workspace_min.array()).all());
  EXPECT_TRUE((spec.safety.workspace_max.array() <= b.workspace_max.array()).all());
  const auto ds = dataset::TrackDataset::open(test::tiny_dataset());
  deployed->reset(0);
  // Growing histories of one episode, as a trial queries them.
  for (int64_t frame = 2; frame < 29; frame += 3) {
    const dataset::Sample s = ds.sample_at("ep_a", frame, 0);
    const std::vector<float> streamed = deployed->predict(s);
    const std::vector<double> full = b.model->predict(policy::collate({s}, b.config, false), 0).to_vector();
    ASSERT_EQ(streamed.size(), full.size());
    for (size_t i = 0; i < full.size(); ++i) ASSERT_NEAR(streamed[i], full[i], 1e-4) << "frame " << frame;
  }
}

// --lag-fill hold: the same weights, the frames not tracked yet held. The streaming encoder
// commits only tracked frames, so as held frames turn into tracked ones query after query, each
// prediction stays the network's full forward pass on the held history.
TEST(BundlePolicy, LagFillOverrideHoldsTheMissingFrames) {
  const fs::path dir = test::tiny_export().bundle;
  EXPECT_EQ(load_bundle_policy(dir)->spec().lag_fill, "truncate");
  const std::unique_ptr<ChunkPolicy> deployed = load_bundle_policy(dir, "hold");
  EXPECT_EQ(deployed->spec().lag_fill, "hold");
  policy::Bundle b = policy::load_bundle(dir);
  b.config.track.lag_fill = "hold";
  const auto ds = dataset::TrackDataset::open(test::tiny_dataset());
  deployed->reset(0);
  bool differs_from_truncated = false;
  for (int64_t frame = 9; frame < 29; frame += 3) {
    const dataset::Sample s = ds.sample_at("ep_a", frame, 6);  // 6 frames behind
    ASSERT_EQ(s.drop, 6);
    const std::vector<float> held = deployed->predict(s);
    const std::vector<double> full = b.model->predict(policy::collate({s}, b.config, false), 0).to_vector();
    ASSERT_EQ(held.size(), full.size());
    for (size_t i = 0; i < full.size(); ++i) ASSERT_NEAR(held[i], full[i], 1e-4) << "frame " << frame;
    policy::PolicyConfig truncating = b.config;
    truncating.track.lag_fill = "truncate";
    const std::vector<double> truncated = b.model->predict(policy::collate({s}, truncating, false), 0).to_vector();
    for (size_t i = 0; i < full.size(); ++i) differs_from_truncated |= std::abs(truncated[i] - full[i]) > 1e-6;
  }
  EXPECT_TRUE(differs_from_truncated);
  EXPECT_THROW(load_bundle_policy(dir, "pad"), Error);
}

// ACT's CVAE through export and deploy: the latent's weights load strictly by name, "zero" gives
// the same chunk in every trial, "sample" one draw per trial held over its queries; a bundle
// without the latent refuses --act-latent.
TEST(BundlePolicy, ActLatentIsZeroOrOneDrawPerTrial) {
  const fs::path bundle = test::train_and_export_tiny("cvae", {{"act_latent_dim", 4}, {"act_cvae_layers", 1}}).bundle;
  const auto ds = dataset::TrackDataset::open(test::tiny_dataset());
  const dataset::Sample s = ds.sample_at("ep_a", 12, 0);
  const auto query = [&](ChunkPolicy& p, uint64_t trial, int calls) {
    p.reset(trial);
    std::vector<float> last;
    for (int i = 0; i < calls; ++i) last = p.predict(s);
    return last;
  };
  const std::unique_ptr<ChunkPolicy> zero = load_bundle_policy(bundle);
  EXPECT_EQ(zero->spec().act_latent, "zero");
  EXPECT_EQ(query(*zero, 1, 1), query(*zero, 2, 1));
  const std::unique_ptr<ChunkPolicy> sample = load_bundle_policy(bundle, "", "sample");
  EXPECT_EQ(sample->spec().act_latent, "sample");
  EXPECT_EQ(query(*sample, 1, 1), query(*sample, 1, 3)) << "the draw is held for the whole trial";
  EXPECT_NE(query(*sample, 1, 1), query(*sample, 2, 1)) << "each trial draws its own";
  EXPECT_NE(query(*sample, 1, 1), query(*zero, 1, 1));
  EXPECT_EQ(load_bundle_policy(test::tiny_export().bundle)->spec().act_latent, "") << "no CVAE, nothing to report";
  try {
    load_bundle_policy(test::tiny_export().bundle, "", "sample");
    FAIL() << "a bundle without the latent accepted --act-latent";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no CVAE latent"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace histpol::runtime

namespace histpol::policy {
namespace {

// The deploy tracker is the one the training tracks were made with, including settings that a
// later tracker version added (absent keys = that feature did not exist yet, so it stays off).
TEST(Export, TrackerSettingsRoundTrip) {
  perception::TrackStageOptions o;
  o.tracker.lk_window_px = 13;
  o.tracker.redetect_every = 5;
  o.tracker.depth_icp = true;
  o.sampling.points_per_object = 7;
  const nlohmann::json j = perception::tracker_config_json(o);
  const perception::TrackerOptions t = perception::tracker_options_from_json(j);
  EXPECT_EQ(t.lk_window_px, 13);
  EXPECT_EQ(t.redetect_every, 5);
  EXPECT_TRUE(t.depth_icp);
  EXPECT_EQ(perception::sampling_options_from_json(j).points_per_object, 7);
  nlohmann::json old = j;
  old.erase("depth_icp");
  old.erase("gripper_hypothesis");
  EXPECT_FALSE(perception::tracker_options_from_json(old).depth_icp);
  EXPECT_FALSE(perception::tracker_options_from_json(old).gripper_hypothesis);
  // The settings of the latest tracker changes are part of the config too, so a store tracked
  // before them is re-tracked rather than skipped as "same config".
  o.tracker.carry_over_still_fit = false;
  o.tracker.gripper_active_frames = 7;
  const nlohmann::json k = perception::tracker_config_json(o);
  EXPECT_NE(k, j);
  EXPECT_FALSE(perception::tracker_options_from_json(k).carry_over_still_fit);
  EXPECT_EQ(perception::tracker_options_from_json(k).gripper_active_frames, 7);
  EXPECT_TRUE(perception::tracker_options_from_json(j).carry_over_still_fit);
  old.erase("carry_over_still_fit");
  old.erase("gripper_active_frames");
  EXPECT_FALSE(perception::tracker_options_from_json(old).carry_over_still_fit);
  EXPECT_GT(perception::tracker_options_from_json(old).gripper_active_frames, 1000);
}

}  // namespace
}  // namespace histpol::policy
