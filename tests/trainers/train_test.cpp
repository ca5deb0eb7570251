// histpol train: a small policy overfits a few episodes, --resume after an interruption is
// bit-identical to an uninterrupted run, and the run directory holds what it promises.
#include "trainers/src/train.hpp"

#include <gtest/gtest.h>

#include <map>
#include <opencv2/imgcodecs.hpp>

#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "tests/trainers/train_fixture.hpp"

namespace histpol::trainers {
namespace {
namespace fs = std::filesystem;

TrainOptions tiny_run(const std::string& name, const std::string& policy = "hist-act") {
  TrainOptions o;
  o.dataset = test::tiny_dataset();
  o.out = test::scratch_path(name);
  o.policy = policy;
  o.progress = false;
  o.policy_overrides = test::tiny_policy();
  o.train.batch_size = 8;
  o.train.warmup_steps = 5;
  o.train.val_every = 10;
  o.train.checkpoint_every = 10;
  o.train.threads = 1;
  return o;
}

TEST(Train, SmallPolicyOverfitsAFewEpisodes) {
  TrainOptions o = tiny_run("overfit");
  o.policy_overrides["dropout"] = 0.0;
  o.train.steps = 400;
  o.train.lr = 3e-3;
  o.train.random_drop = false;
  const TrainSummary s = run_training(o);
  EXPECT_EQ(s.steps, 400);
  // L1 on normalised actions: from ~0.5 at initialisation to a few hundredths.
  EXPECT_LT(s.train_loss, 0.06);
  EXPECT_GT(s.parameters, 1000);
  for (const char* f : {"config.json", "checkpoint.safetensors", "model.safetensors", "loss_curve.png", "losses.csv"})
    EXPECT_TRUE(fs::exists(o.out / f)) << f;
  const cv::Mat png = cv::imread((o.out / "loss_curve.png").string());
  EXPECT_EQ(png.cols, 800);
  const auto config = nlohmann::json::parse(read_file(o.out / "config.json"));
  EXPECT_EQ(config["policy"]["d_model"], 16);
  EXPECT_EQ(config["train"]["steps"], 400);
}

// start_fraction draws that share of a batch from each episode's first start_frames samples, and
// at 0 leaves the sample stream exactly as it was.
TEST(Train, StartFractionDrawsTheReachFromTheReadyPose) {
  const dataset::TrackDataset ds = dataset::TrackDataset::open(test::tiny_dataset());
  std::map<std::string, int64_t> first;  // each episode's first sample
  for (const auto& e : ds.config().at("episodes"))
    first[e.at("name").get<std::string>()] = std::max<int64_t>(1, e.at("robot_start_index").get<int64_t>());
  TrainConfig c;
  c.batch_size = 64;
  c.start_frames = 3;
  const std::vector<int64_t> starts = start_samples(ds, c);
  ASSERT_EQ(starts.size(), 6u) << "3 samples from each of the 2 training episodes";
  for (int64_t i : starts) EXPECT_LT(ds.frames_after_start(dataset::Split::kTrain, i), 3);
  const auto after_start = [&](const dataset::Sample& s) { return s.frame - first.at(s.episode); };

  c.start_fraction = 1.0;
  for (const auto& s : draw_batch(ds, c, starts, 7)) EXPECT_LT(after_start(s), 3) << s.episode << " frame " << s.frame;
  c.start_fraction = 0.5;
  int early = 0, drawn = 0;
  for (int64_t step = 0; step < 20; ++step)
    for (const auto& s : draw_batch(ds, c, starts, step)) early += after_start(s) < 3, ++drawn;
  // Half from the pool, plus the uniform half's share of it (6 of the training samples).
  const double expected = 0.5 + 0.5 * 6.0 / static_cast<double>(ds.size(dataset::Split::kTrain));
  EXPECT_NEAR(static_cast<double>(early) / drawn, expected, 0.06);

  // At 0 the stream is that of a config without the keys.
  c.start_fraction = 0;
  TrainConfig plain;
  plain.batch_size = 64;
  const auto a = draw_batch(ds, c, starts, 3), b = draw_batch(ds, plain, {}, 3);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].frame, b[i].frame);
    EXPECT_EQ(a[i].episode, b[i].episode);
  }
  EXPECT_THROW(TrainConfig::from_json({{"start_fraction", 1.5}}), Error);
  EXPECT_THROW(TrainConfig::from_json({{"start_frames", -1}}), Error);
}

// image_dropout masks that share of each batch's images, from its own stream, and a run without
// the image (policy.use_image false) trains and saves no image encoder.
TEST(Train, ImageDropoutMasksThatShareOfTheSamplesAndTheImagelessPolicyTrains) {
  TrainConfig c;
  EXPECT_FALSE(image_dropout_mask(c, 0, 64).defined()) << "0: no mask, as before the key";
  c.image_dropout = 0.3;
  int64_t dropped = 0, drawn = 0;
  for (int64_t step = 0; step < 50; ++step) {
    const ag::Tensor m = image_dropout_mask(c, step, 64);
    ASSERT_EQ(m.shape(), (ag::Shape{64}));
    for (int64_t i = 0; i < 64; ++i) dropped += m.data<uint8_t>()[i], ++drawn;
  }
  EXPECT_NEAR(static_cast<double>(dropped) / drawn, 0.3, 0.03);
  EXPECT_EQ(image_dropout_mask(c, 7, 64).to_vector(), image_dropout_mask(c, 7, 64).to_vector()) << "a function of the step";
  EXPECT_NE(image_dropout_mask(c, 7, 64).to_vector(), image_dropout_mask(c, 8, 64).to_vector());
  EXPECT_EQ(TrainConfig::from_json({{"image_dropout", 0.5}}).image_dropout, 0.5);
  EXPECT_THROW(TrainConfig::from_json({{"image_dropout", 1.0}}), Error);
  EXPECT_THROW(TrainConfig::from_json({{"image_dropout", -0.1}}), Error);
  policy::PolicyConfig rise;
  rise.policy = "rise";
  rise.obs = "cloud";
  const auto warnings = config_warnings(rise, c);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("train.image_dropout has no effect"), std::string::npos) << warnings[0];
  policy::PolicyConfig imageless;
  imageless.use_image = false;
  c.image_shift_px = 4;
  const auto unused = config_warnings(imageless, c);
  ASSERT_EQ(unused.size(), 2u);
  EXPECT_NE(unused[0].find("train.image_dropout has no effect on a policy with policy.use_image false"), std::string::npos) << unused[0];
  EXPECT_NE(unused[1].find("train.image_shift_px"), std::string::npos) << unused[1];

  TrainOptions o = tiny_run("imageless");
  o.train.steps = 20;
  o.policy_overrides["use_image"] = false;
  const TrainSummary s = run_training(o);
  EXPECT_EQ(s.steps, 20);
  EXPECT_FALSE(s.config.use_image);
  const std::string weights = read_file(o.out / "model.safetensors");
  EXPECT_EQ(weights.find("image_encoder"), std::string::npos) << "no CNN weights";
  EXPECT_NE(weights.find("track_encoder"), std::string::npos);

  TrainOptions dropping = tiny_run("image_dropout");
  dropping.train.steps = 20;
  dropping.train.image_dropout = 0.5;
  EXPECT_EQ(run_training(dropping).steps, 20);
  const auto config = nlohmann::json::parse(read_file(dropping.out / "config.json"));
  EXPECT_EQ(config["train"]["image_dropout"], 0.5);
}

TEST(Train, ResumeAfterInterruptionIsBitIdentical) {
  TrainOptions full = tiny_run("full");
  full.train.steps = 30;
  run_training(full);

  TrainOptions cut = tiny_run("cut");
  cut.train.steps = 30;
  cut.stop_after = 17;  // killed after step 17: steps 11-17 are lost, the checkpoint is at 10
  const TrainSummary first = run_training(cut);
  EXPECT_EQ(first.steps, 17);
  EXPECT_FALSE(fs::exists(cut.out / "model.safetensors"));
  cut.stop_after = 0;
  cut.resume = true;
  const TrainSummary second = run_training(cut);
  EXPECT_EQ(second.resumed_from, 10);
  EXPECT_EQ(second.steps, 30);
  EXPECT_EQ(read_file(cut.out / "model.safetensors"), read_file(full.out / "model.safetensors"));
  EXPECT_EQ(read_file(cut.out / "checkpoint.safetensors"), read_file(full.out / "checkpoint.safetensors"));
  EXPECT_EQ(read_file(cut.out / "losses.csv"), read_file(full.out / "losses.csv"));
}

// The diffusion heads add an EMA and sampling noise; both must survive the interruption too.
TEST(Train, DiffusionPolicyResumesBitIdenticallyWithItsEma) {
  auto run = [](const std::string& name, int64_t stop_after) {
    TrainOptions o = tiny_run(name, "hist-dp");
    o.policy_overrides["diffusion_hidden"] = 32;
    o.policy_overrides["diffusion_inference_steps"] = 4;
    o.train.steps = 20;
    o.stop_after = stop_after;
    run_training(o);
    if (stop_after > 0) {
      o.stop_after = 0;
      o.resume = true;
      EXPECT_EQ(run_training(o).resumed_from, 10);
    }
    return o.out;
  };
  const fs::path full = run("dp_full", 0), cut = run("dp_cut", 13);
  EXPECT_EQ(read_file(cut / "model.safetensors"), read_file(full / "model.safetensors"));
  EXPECT_EQ(read_file(cut / "checkpoint.safetensors"), read_file(full / "checkpoint.safetensors"));
  const auto config = nlohmann::json::parse(read_file(full / "config.json"));
  EXPECT_EQ(config["policy"]["policy"], "hist-dp");
}

TEST(Train, RefusesToOverwriteOrResumeTheWrongRun) {
  TrainOptions o = tiny_run("guard");
  o.train.steps = 10;
  run_training(o);
  try {
    run_training(o);
    FAIL() << "a second run into the same --out must be refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--resume"), std::string::npos) << e.what();
  }
  o.resume = true;
  o.policy_overrides["d_model"] = 32;
  try {
    run_training(o);
    FAIL() << "resuming with another architecture must be refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("different config"), std::string::npos) << e.what();
  }
  TrainOptions fresh = tiny_run("noresume");
  fresh.resume = true;
  EXPECT_THROW(run_training(fresh), Error);
}

TEST(Train, ConfigFileErrorsNameTheKey) {
  TrainOptions o = tiny_run("badconfig");
  fs::create_directories(o.out);
  const fs::path cfg = o.out / "cfg.json";
  auto message = [&](const std::string& text) {
    write_file_atomic(cfg, text);
    o.config_file = cfg;
    try {
      run_training(o);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(R"({"train": {"stpes": 3}})").find("stpes"), std::string::npos);
  EXPECT_NE(message(R"({"policy": {"horizon": 99}})").find("fixed by the dataset"), std::string::npos);
  EXPECT_NE(message(R"({"optimizer": {}})").find("optimizer"), std::string::npos);
  EXPECT_NE(message(R"({"policy": {"policy": "act"}})").find("--policy"), std::string::npos);
  EXPECT_NE(message(R"({"train": {"lr": -1}})").find("lr"), std::string::npos);
  EXPECT_NE(message(R"({"train": {"drop_probability": 1.5}})").find("drop_probability"), std::string::npos);
  EXPECT_NE(message("{not json").find("invalid JSON"), std::string::npos);
}

TEST(Train, ConfigWarningsNameTheSettingThatDoesNothingOrHurts) {
  auto policy = [](const std::string& name, bool wrist = false) {
    policy::PolicyConfig c;
    c.policy = name;
    c.obs = c.uses_cloud() ? "cloud" : "image";
    c.wrist_camera = wrist;
    return c;
  };
  TrainConfig se3;
  se3.se3_augment = true;
  TrainConfig plain;
  // The measured recipes warn about nothing.
  EXPECT_TRUE(config_warnings(policy("hist-act"), se3).empty());
  EXPECT_TRUE(config_warnings(policy("hist-rise"), se3).empty());
  EXPECT_TRUE(config_warnings(policy("rise"), se3).empty());
  EXPECT_TRUE(config_warnings(policy("act", true), plain).empty());
  EXPECT_TRUE(config_warnings(policy("hist-dp", true), plain).empty());

  auto only = [](const std::vector<std::string>& w, const std::string& key) {
    return w.size() == 1 && w[0].find(key) != std::string::npos;
  };
  const auto wrist = config_warnings(policy("hist-act", true), se3);
  EXPECT_TRUE(only(wrist, "train.se3_augment")) << testing::PrintToString(wrist);
  EXPECT_NE(wrist[0].find("wrist"), std::string::npos);
  TrainConfig shifted_image = plain;
  shifted_image.image_shift_px = 4;
  EXPECT_TRUE(only(config_warnings(policy("rise"), shifted_image), "train.image_shift_px"));
  EXPECT_TRUE(config_warnings(policy("act"), shifted_image).empty());
  TrainConfig warp_alone = plain;
  warp_alone.se3_warp_image = true;
  EXPECT_TRUE(only(config_warnings(policy("hist-act"), warp_alone), "without train.se3_augment"));
  TrainConfig warp = se3;
  warp.se3_warp_image = true;
  EXPECT_TRUE(config_warnings(policy("act"), warp).empty());  // the warped image agrees with the shift
  EXPECT_TRUE(only(config_warnings(policy("hist-rise"), warp), "point-cloud"));
  EXPECT_TRUE(only(config_warnings(policy("act"), se3), "Markovian"));
  EXPECT_TRUE(only(config_warnings(policy("dp"), se3), "Markovian"));
}

TEST(Train, TheSummaryCarriesTheConfigWarningsAndTrainingGoesOn) {
  TrainOptions o = tiny_run("warned", "act");
  o.train.steps = 2;
  o.train.se3_augment = true;
  const TrainSummary s = run_training(o);
  EXPECT_EQ(s.steps, 2);
  ASSERT_EQ(s.warnings.size(), 1u);
  EXPECT_NE(s.warnings[0].find("train.se3_augment"), std::string::npos);
  EXPECT_TRUE(fs::exists(o.out / "model.safetensors"));
}

}  // namespace
}  // namespace histpol::trainers
