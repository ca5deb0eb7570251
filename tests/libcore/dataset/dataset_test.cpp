// Track datasets: random drop removes exactly the sampled frames, histories include the
// pre-loaded frames, action chunks repeat the last frame, normalisation round-trips, and the
// 6D rotation follows pytorch3d's convention.
#include "libcore/dataset/dataset.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <opencv2/core.hpp>

#include "formats/ingest/ingest.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/dataset/rotation6d.hpp"
#include "libcore/perception/track_stage.hpp"
#include "tests/formats/ingest/rise_fixture.hpp"
#include "tests/support/scratch.hpp"
#include "tests/support/tracked_store.hpp"

using namespace histpol;
using namespace histpol::dataset;
namespace fs = std::filesystem;

namespace {

// A 30-frame episode (the first 6 pre-loaded) tracked with end-effector points, as a dataset.
// The fixture's dataset settings: end-effector tracks, 8-step chunks, 32x24 images.
DatasetOptions fixture_dataset_options(const fs::path& root, const std::string& out_name) {
  DatasetOptions d;
  d.store = root / "store";
  d.out = root / out_name;
  d.tracks = "ee";
  d.horizon = 8;
  d.drop_max = 5;
  d.val_frac = 0.5;
  d.image_width = 32;
  d.image_height = 24;
  d.progress = false;
  return d;
}

struct Built {
  fs::path dir;
  test::RiseFixture fx;
};

const Built& built() {
  static Built b = [] {
    Built out;
    out.dir = test::scratch_dir("dataset");
    out.fx.frames = 30;
    out.fx.write_calibration(out.dir / "src");
    out.fx.write_episode(out.dir / "src", "ep_a", out.fx.timestamp(6));
    out.fx.write_episode(out.dir / "src", "ep_b", out.fx.timestamp(6));
    perception::TrackStageOptions to;
    to.tracker.kind = perception::TrackerKind::kEndEffector;
    to.variant = "ee";
    test::ingest_and_track(out.dir / "src", out.dir / "store", to);
    build_dataset(fixture_dataset_options(out.dir, "ds"));
    return out;
  }();
  return b;
}

}  // namespace

TEST(Rotation6d, FirstTwoRowsAndGramSchmidtRoundTrip) {
  Pose7 p;
  p << 0, 0, 0, 0.3, 0.5, -0.2, 0.78;
  const Eigen::Matrix3d R = pose7_to_matrix(p).topLeftCorner<3, 3>();
  const auto r6 = rotation_to_6d(R);
  EXPECT_DOUBLE_EQ(r6[1], R(0, 1));
  EXPECT_DOUBLE_EQ(r6[3], R(1, 0));
  EXPECT_LT((rotation_from_6d(r6) - R).norm(), 1e-12);
  Eigen::Matrix<double, 6, 1> noisy = r6 * 3.0;
  noisy[4] += 0.2;  // any network output decodes to a rotation
  const Eigen::Matrix3d Q = rotation_from_6d(noisy);
  EXPECT_LT((Q * Q.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(Q.determinant(), 1.0, 1e-12);
}

TEST(Normalization, RoundTripsAndMapsTheWorkspaceToUnitRange) {
  Normalization n;
  double a[10] = {n.trans_min.x(), n.trans_max.y(), 0.25, 1, 0, 0, 0, 1, 0, 0.11};
  double b[10];
  std::copy(a, a + 10, b);
  n.normalize_action(b);
  EXPECT_DOUBLE_EQ(b[0], -1);
  EXPECT_DOUBLE_EQ(b[1], 1);
  EXPECT_DOUBLE_EQ(b[9], 1);
  n.denormalize_action(b);
  for (int i = 0; i < 10; ++i) EXPECT_NEAR(a[i], b[i], 1e-12);
  EXPECT_EQ(Normalization::from_json(n.to_json()).trans_max, n.trans_max);
}

TEST(Dataset, SplitsEpisodesAndCountsRobotFramesOnly) {
  const TrackDataset ds = TrackDataset::open(built().dir / "ds");
  // 30 frames, robot from frame 6: samples at t = 6 .. 28 (frame 29 has no next action).
  EXPECT_EQ(ds.size(Split::kTrain), 23);
  EXPECT_EQ(ds.size(Split::kVal), 23);
  EXPECT_EQ(ds.horizon(), 8);
  EXPECT_EQ(ds.config()["obs"], "image");
  // Samples count from the robot's start (frame 6), and an index outside the split is refused
  // with the split's size, by sample() and frames_after_start() alike.
  EXPECT_EQ(ds.frames_after_start(Split::kTrain, 0), 0);
  EXPECT_EQ(ds.frames_after_start(Split::kVal, 22), 22);
  std::mt19937_64 rng(0);
  for (const int64_t index : {int64_t{-1}, int64_t{23}}) {
    try {
      ds.sample(Split::kVal, index, rng, AugmentOptions{});
      ADD_FAILURE() << "index " << index << " was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("outside the 23 val samples"), std::string::npos) << e.what();
    }
    EXPECT_THROW(ds.frames_after_start(Split::kTrain, index), Error);
  }
}

TEST(Dataset, DropRemovesExactlyTheMostRecentFrames) {
  const TrackDataset ds = TrackDataset::open(built().dir / "ds");
  const Sample full = ds.sample_at("ep_a", 20, 0);
  EXPECT_EQ(full.history, 20) << "frames [0, t) — pre-loaded frames included";
  for (int d = 1; d <= 5; ++d) {
    const Sample s = ds.sample_at("ep_a", 20, d);
    ASSERT_EQ(s.history, 20 - d);
    EXPECT_EQ(s.drop, d);
    // Same tracks, just the last d frames missing.
    const int N = s.num_objects, K = s.points_per_object;
    for (int nk = 0; nk < N * K; ++nk)
      for (int f = 0; f < s.history; ++f)
        for (int c = 0; c < 3; ++c)
          ASSERT_EQ(s.tracks[(static_cast<size_t>(nk) * s.history + f) * 3 + c],
                    full.tracks[(static_cast<size_t>(nk) * full.history + f) * 3 + c]);
  }
  EXPECT_EQ(ds.sample_at("ep_a", 3, 10).history, 1) << "at least one frame of history remains";
}

TEST(Dataset, TracksAreDisplacementsFromTheFirstFrame) {
  const TrackDataset ds = TrackDataset::open(built().dir / "ds");
  const Sample s = ds.sample_at("ep_a", 25, 0);
  const auto& fx = built().fx;
  // EE point 0 is the TCP itself: its normalised displacement is (tcp_f - tcp_0) / range.
  const int f = 24;
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(s.tracks[static_cast<size_t>(f) * 3 + c],
                std::clamp((fx.tcp(f)[c] - fx.tcp(0)[c]) / ds.normalization().rel_track_range[c], -1.0, 1.0), 1e-5);
  EXPECT_EQ(s.track_visible[static_cast<size_t>(f)], 1);
  // The absolute position of each point at the last history frame, in the workspace's [-1, 1].
  ASSERT_EQ(s.track_position.size(), static_cast<size_t>(s.num_objects) * s.points_per_object * 3);
  const auto& n = ds.normalization();
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(s.track_position[static_cast<size_t>(c)],
                std::clamp((fx.tcp(24)[c] - n.trans_min[c]) / (n.trans_max[c] - n.trans_min[c]) * 2 - 1, -1.0, 1.0), 1e-5);
}

TEST(Dataset, ActionChunkIsTheNextFramesWithTheLastRepeated) {
  const TrackDataset ds = TrackDataset::open(built().dir / "ds");
  const auto& fx = built().fx;
  const Sample s = ds.sample_at("ep_a", 26, 0);
  ASSERT_EQ(s.actions.size(), 8u * 10u);
  for (int h = 0; h < 8; ++h) {
    const int frame = std::min(26 + 1 + h, 29);
    double a[10];
    for (int k = 0; k < 10; ++k) a[k] = s.actions[static_cast<size_t>(h) * 10 + k];
    ds.normalization().denormalize_action(a);
    EXPECT_NEAR(a[0], fx.tcp(frame)[0], 1e-6) << "h = " << h;
    EXPECT_NEAR(a[9], fx.gripper_command_m(frame - 1), 1e-6) << "the gripper label is the command, not the width";
  }
  double p[10];
  for (int k = 0; k < 10; ++k) p[k] = s.proprio[static_cast<size_t>(k)];
  ds.normalization().denormalize_action(p);
  EXPECT_NEAR(p[2], fx.tcp(26)[2], 1e-6) << "proprioception is frame t";
  EXPECT_EQ(s.image.size(), cv::Size(32, 24));
}

TEST(Dataset, TheGripperLabelIsTheCommandThatDroveEachFrame) {
  // The fixture closes at frame 15: commanded 5 mm, measured 20 mm (the fingers stop on the object).
  const TrackDataset ds = TrackDataset::open(built().dir / "ds");
  const auto& fx = built().fx;
  const Sample s = ds.sample_at("ep_a", 12, 0);
  auto gripper = [&](const std::vector<float>& v, size_t h) {
    double a[10];
    for (int k = 0; k < 10; ++k) a[k] = v[h * 10 + k];
    ds.normalization().denormalize_action(a);
    return a[9];
  };
  EXPECT_NEAR(gripper(s.actions, 2), 0.08, 1e-6) << "frame 15 was driven by frame 14's open command";
  EXPECT_NEAR(gripper(s.actions, 3), 0.005, 1e-6) << "frame 16 by frame 15's closing command";
  EXPECT_NEAR(gripper(s.proprio, 0), fx.gripper_width_m(12), 1e-6) << "proprioception is the measured width";
  const Sample held = ds.sample_at("ep_a", 20, 0);
  EXPECT_NEAR(gripper(held.proprio, 0), 0.02, 1e-6);
  EXPECT_NEAR(gripper(held.actions, 0), 0.005, 1e-6);

  // A store that kept one width (RISE's own recordings): the label is the next frame's width.
  const fs::path dir = test::scratch_dir("dataset_one_width");
  fx.write_calibration(dir / "src");
  fx.write_episode(dir / "src", "ep_a", fx.timestamp(6));
  fx.write_episode(dir / "src", "ep_b", fx.timestamp(6));
  for (const auto* e : {"ep_a", "ep_b"}) ASSERT_GT(fs::remove_all(fx.episode_dir(dir / "src", e) / ("cam_" + fx.serial) / "gripper_info"), 0u);
  perception::TrackStageOptions to;
  to.tracker.kind = perception::TrackerKind::kEndEffector;
  to.variant = "ee";
  test::ingest_and_track(dir / "src", dir / "store", to);
  build_dataset(fixture_dataset_options(dir, "ds"));
  const TrackDataset one = TrackDataset::open(dir / "ds");
  const Sample o = one.sample_at("ep_a", 12, 0);
  for (size_t h = 0; h < 8; ++h)
    EXPECT_NEAR(gripper(o.actions, h), fx.gripper_command_m(static_cast<int>(13 + h)), 1e-6) << "h = " << h;
  EXPECT_FALSE(fs::exists(dir / "ds" / "episodes" / "ep_a" / "gripper_command.npy"));
}

TEST(Dataset, TrainingSamplesDrawDropsValidationNever) {
  const TrackDataset ds = TrackDataset::open(built().dir / "ds");
  std::mt19937_64 rng(1);
  std::set<int> drops;
  for (int i = 0; i < 200; ++i) {
    const Sample s = ds.sample(Split::kTrain, 15, rng);
    EXPECT_GE(s.drop, 0);
    EXPECT_LE(s.drop, 5);
    drops.insert(s.drop);
    EXPECT_EQ(ds.sample(Split::kVal, 15, rng).drop, 0);
  }
  EXPECT_EQ(drops.size(), 6u) << "every drop in U{0..5} occurs";
  EXPECT_THROW(ds.sample(Split::kVal, 1000, rng), Error);
}

TEST(Dataset, DropProbabilityIsTheShareOfSamplesThatDrop) {
  const TrackDataset ds = TrackDataset::open(built().dir / "ds");
  AugmentOptions aug;
  aug.drop_probability = 0.0;
  std::mt19937_64 rng(3);
  for (int i = 0; i < 100; ++i) ASSERT_EQ(ds.sample(Split::kTrain, 15, rng, aug).drop, 0);
  // At 0.5 a sample keeps every frame with probability 0.5 + 0.5 / 6 (a drop of 0 is one of
  // six values in U{0..5}): 7/12 of 2,000 samples, give or take 5 standard deviations (55).
  aug.drop_probability = 0.5;
  int kept = 0;
  for (int i = 0; i < 2000; ++i) kept += ds.sample(Split::kTrain, 15, rng, aug).drop == 0;
  EXPECT_NEAR(kept, 2000.0 * 7 / 12, 5 * std::sqrt(2000.0 * 7 / 12 * 5 / 12));
  // Probability 1 draws exactly what the default does, so old runs replay bit-identically.
  aug.drop_probability = 1.0;
  std::mt19937_64 a(9), b(9);
  for (int i = 0; i < 50; ++i) ASSERT_EQ(ds.sample(Split::kTrain, 15, a, aug).drop, ds.sample(Split::kTrain, 15, b).drop);
}

// --successful-only leaves out the episodes the store marks unsuccessful (rating below 2): no
// sample comes from them, the dataset's config names them, and a store of nothing else is an
// error that says so. Without the flag they are kept.
TEST(Dataset, SuccessfulOnlyLeavesOutTheFailedDemonstrations) {
  const fs::path dir = test::scratch_dir("dataset_successful_only");
  test::RiseFixture fx;
  fx.frames = 20;
  fx.write_calibration(dir / "src");
  fx.write_episode(dir / "src", "ep_good_1");
  fx.rating = 1;
  fx.write_episode(dir / "src", "ep_failed");
  fx.rating = 8;
  fx.write_episode(dir / "src", "ep_good_2");
  perception::TrackStageOptions to;
  to.tracker.kind = perception::TrackerKind::kEndEffector;
  to.variant = "ee";
  test::ingest_and_track(dir / "src", dir / "store", to);

  DatasetOptions d = fixture_dataset_options(dir, "ds_all");
  d.val_frac = 0;
  const DatasetSummary all = build_dataset(d);
  EXPECT_EQ(all.episodes_train, 3);
  EXPECT_TRUE(all.skipped_unsuccessful.empty());

  d.out = dir / "ds_good";
  d.successful_only = true;
  const DatasetSummary good = build_dataset(d);
  EXPECT_EQ(good.episodes_train, 2);
  EXPECT_EQ(good.skipped_unsuccessful, std::vector<std::string>{"ep_failed"});
  EXPECT_EQ(good.samples_train * 3, all.samples_train * 2);  // the three have the same length
  const TrackDataset ds = TrackDataset::open(d.out);
  std::mt19937_64 rng(3);
  for (int64_t i = 0; i < ds.size(Split::kTrain); ++i) EXPECT_NE(ds.sample(Split::kTrain, i, rng).episode, "ep_failed");
  EXPECT_THROW(ds.sample_at("ep_failed", 5, 0), Error);

  // A store whose every episode failed leaves nothing to train on.
  const fs::path bad = test::scratch_dir("dataset_successful_only_none");
  fx.rating = 1;
  fx.write_calibration(bad / "src");
  fx.write_episode(bad / "src", "ep_failed");
  test::ingest_and_track(bad / "src", bad / "store", to);
  DatasetOptions none = fixture_dataset_options(bad, "ds");
  none.successful_only = true;
  try {
    build_dataset(none);
    ADD_FAILURE() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("unsuccessful"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
  fs::remove_all(bad);
}

TEST(Dataset, FitWorkspaceNormalisesOverTheDemonstrationsRange) {
  const Built& b = built();
  DatasetOptions d = fixture_dataset_options(b.dir, "ds_fit");
  d.fit_workspace_margin_m = 0.02;
  build_dataset(d);
  const TrackDataset ds = TrackDataset::open(d.out);
  const Normalization& n = ds.normalization();
  // The box is the TCP range of every frame of both episodes (the same trajectory), plus 2 cm.
  for (int c = 0; c < 3; ++c) {
    double lo = 1e9, hi = -1e9;
    for (int t = 0; t < b.fx.frames; ++t) lo = std::min(lo, b.fx.tcp(t)[c]), hi = std::max(hi, b.fx.tcp(t)[c]);
    EXPECT_NEAR(n.trans_min[c], lo - 0.02, 1e-6) << c;
    EXPECT_NEAR(n.trans_max[c], hi + 0.02, 1e-6) << c;
  }
  // Actions stay raw on disk: a sample de-normalises to the same TCP as with the fixed box.
  const Sample s = ds.sample_at("ep_a", 10, 0);
  double a[10];
  for (int k = 0; k < 10; ++k) a[k] = s.actions[static_cast<size_t>(k)];
  n.denormalize_action(a);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b.fx.tcp(11)[c], 1e-5);
  for (int c = 0; c < 3; ++c) EXPECT_LE(std::abs(s.actions[static_cast<size_t>(c)]), 1.0f);
  // The crop box stays the fixed workspace, so a fitted cloud dataset sees what a fixed one sees.
  EXPECT_EQ(n.crop_min, Normalization{}.crop_min);
  EXPECT_EQ(n.crop_max, Normalization{}.crop_max);
  d.obs = "cloud";
  d.out = b.dir / "ds_fit_cloud";
  build_dataset(d);
  DatasetOptions fixed = fixture_dataset_options(b.dir, "ds_fixed_cloud");
  fixed.obs = "cloud";
  build_dataset(fixed);
  const Sample fitted_cloud = TrackDataset::open(d.out).sample_at("ep_a", 10, 0);
  const Sample fixed_cloud = TrackDataset::open(fixed.out).sample_at("ep_a", 10, 0);
  ASSERT_FALSE(fitted_cloud.cloud.empty());
  EXPECT_EQ(fitted_cloud.cloud, fixed_cloud.cloud);
  int64_t outside_action_box = 0;
  for (size_t i = 0; i < fitted_cloud.cloud.size(); i += 6) {
    const Eigen::Vector3d p(fitted_cloud.cloud[i], fitted_cloud.cloud[i + 1], fitted_cloud.cloud[i + 2]);
    outside_action_box += (p.array() < n.trans_min.array()).any() || (p.array() > n.trans_max.array()).any();
  }
  EXPECT_GT(outside_action_box, 0) << "the table around the TCP's range is in the cloud";
  EXPECT_NE(TrackDataset::open(d.out).normalization().trans_min, Normalization{}.trans_min);
}

TEST(Normalization, PositionDistanceIsTheDistanceOfTheDenormalisedTargets) {
  Normalization n;
  n.trans_min = {0.3, -0.2, 0.0};
  n.trans_max = {0.7, 0.2, 0.4};
  // Opposite corners of the box in x and y, the same z: the box's xy diagonal.
  const double a[10] = {-1, -1, 0.5, 1, 0, 0, 0, 1, 0, 0}, b[10] = {1, 1, 0.5, 0, 1, 0, 1, 0, 0, 1};
  EXPECT_NEAR(n.position_distance_m(a, b), std::hypot(0.4, 0.4), 1e-15);
  EXPECT_EQ(n.position_distance_m(a, a), 0.0);
  // Bit for bit what denormalising both and measuring gives (evaluate's errors depend on it).
  const double c[10] = {0.137, -0.61, 0.93, 1, 0, 0, 0, 1, 0, 0.2};
  double pc[10], pb[10];
  std::copy(c, c + 10, pc);
  std::copy(b, b + 10, pb);
  n.denormalize_action(pc);
  n.denormalize_action(pb);
  const double direct = std::sqrt((pc[0] - pb[0]) * (pc[0] - pb[0]) + (pc[1] - pb[1]) * (pc[1] - pb[1]) + (pc[2] - pb[2]) * (pc[2] - pb[2]));
  EXPECT_EQ(n.position_distance_m(c, b), direct);
}

TEST(Normalization, WithoutACropBoxTheCropIsTheActionBox) {
  Normalization n;
  n.trans_min = {0.3, -0.2, 0.0};
  n.trans_max = {0.7, 0.2, 0.4};
  nlohmann::json old = n.to_json();
  old.erase("crop_min");
  old.erase("crop_max");
  const Normalization read = Normalization::from_json(old);
  EXPECT_EQ(read.crop_min, n.trans_min);
  EXPECT_EQ(read.crop_max, n.trans_max);
  EXPECT_TRUE(read.in_crop_box({0.5, 0.0, 0.2}));
  EXPECT_FALSE(read.in_crop_box({0.8, 0.0, 0.2}));
  EXPECT_EQ(Normalization::from_json(n.to_json()).crop_max, Normalization{}.crop_max);
}

TEST(Dataset, ImageShiftMovesContentAndReplicatesEdges) {
  cv::Mat img(6, 8, CV_8UC3);
  for (int y = 0; y < 6; ++y)
    for (int x = 0; x < 8; ++x) img.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>(x), static_cast<uint8_t>(y), 7);
  const cv::Mat s = shift_image(img, 2, -1);
  ASSERT_EQ(s.size(), img.size());
  for (int y = 0; y < 6; ++y)
    for (int x = 0; x < 8; ++x) {
      // Output (x, y) shows input (x - 2, y + 1), clamped to the image (replicated edge).
      const int sx = std::clamp(x - 2, 0, 7), sy = std::clamp(y + 1, 0, 5);
      EXPECT_EQ(s.at<cv::Vec3b>(y, x), img.at<cv::Vec3b>(sy, sx)) << x << "," << y;
    }
  EXPECT_EQ(cv::norm(shift_image(img, 0, 0), img, cv::NORM_INF), 0);
}

TEST(Dataset, ImageShiftAugmentsTrainingSamplesOnlyAndOnlyTheImage) {
  const TrackDataset ds = TrackDataset::open(built().dir / "ds");
  AugmentOptions aug;
  aug.random_drop = false;
  aug.image_shift_px = 3;
  std::mt19937_64 rng(3);
  int shifted = 0;
  for (int i = 0; i < 20; ++i) {
    const Sample s = ds.sample(Split::kTrain, 15, rng, aug);
    const Sample plain = ds.sample_at(s.episode, s.frame, 0);
    EXPECT_EQ(s.actions, plain.actions);
    EXPECT_EQ(s.tracks, plain.tracks);
    ASSERT_EQ(s.image.size(), plain.image.size());
    shifted += cv::norm(s.image, plain.image, cv::NORM_INF) > 0;
    const Sample v = ds.sample(Split::kVal, 3, rng, aug);
    EXPECT_EQ(cv::norm(v.image, ds.sample_at(v.episode, v.frame, 0).image, cv::NORM_INF), 0) << "validation is never shifted";
  }
  EXPECT_GT(shifted, 10) << "most draws of U{-3..3}^2 move the image";
}

TEST(Dataset, Se3AugmentationMovesActionsAndTracksConsistently) {
  const TrackDataset ds = TrackDataset::open(built().dir / "ds");
  AugmentOptions aug;
  aug.se3 = true;
  aug.random_drop = false;
  std::mt19937_64 rng(7);
  const Sample plain = ds.sample_at(ds.config()["episodes"][0]["split"] == "train" ? "ep_a" : "ep_b", 0 + 10, 0);
  Sample moved;
  for (int i = 0; i < 1000; ++i) {
    moved = ds.sample(Split::kTrain, 4, rng, aug);  // frame 10 of the training episode
    if (moved.frame == 10) break;
  }
  ASSERT_EQ(moved.frame, 10);
  // Rigid motion preserves the distance travelled by the TCP over the chunk and by each track.
  auto position = [&](const Sample& s, int h) {
    double a[10];
    for (int k = 0; k < 10; ++k) a[k] = s.actions[static_cast<size_t>(h) * 10 + k];
    ds.normalization().denormalize_action(a);
    return Eigen::Vector3d(a[0], a[1], a[2]);
  };
  EXPECT_NEAR((position(plain, 7) - position(plain, 0)).norm(), (position(moved, 7) - position(moved, 0)).norm(), 1e-6);
  const Eigen::Vector3d t_plain(plain.tracks[27], plain.tracks[28], plain.tracks[29]);
  const Eigen::Vector3d t_moved(moved.tracks[27], moved.tracks[28], moved.tracks[29]);
  EXPECT_NEAR(t_plain.norm(), t_moved.norm(), 1e-5);
}

TEST(Dataset, RecordsTheFixedCameraAtTheCachedImageSize) {
  const TrackDataset ds = TrackDataset::open(built().dir / "ds");
  const auto& cam = ds.config()["episodes"][0].at("image_camera");
  EXPECT_EQ(cam.at("width"), 32);
  EXPECT_EQ(cam.at("height"), 24);
  EXPECT_EQ(cam.at("mount"), "fixed");
  // The fixture's 640 x 480 intrinsics, scaled by 1/20.
  const double fx = cam.at("K")[0][0];
  EXPECT_GT(fx, 5);
  EXPECT_LT(fx, 100);
}

TEST(Dataset, Se3WarpMovesTheImageWithTheSceneAndOnlyWhenAsked) {
  const TrackDataset ds = TrackDataset::open(built().dir / "ds");
  AugmentOptions aug;
  aug.se3 = true;
  aug.max_shift_m = 0.1;
  aug.random_drop = false;
  int warped = 0;
  std::mt19937_64 rng(11);
  for (int i = 0; i < 10; ++i) {
    std::mt19937_64 again = rng;
    const Sample fixed = ds.sample(Split::kTrain, 5, rng, aug);
    EXPECT_EQ(cv::norm(fixed.image, ds.sample_at(fixed.episode, fixed.frame, 0).image, cv::NORM_INF), 0) << "warp off: image stays";
    aug.se3_warp_image = true;
    const Sample moved = ds.sample(Split::kTrain, 5, again, aug);
    aug.se3_warp_image = false;
    EXPECT_EQ(moved.actions, fixed.actions) << "the same draw moves the actions alike";
    EXPECT_EQ(moved.tracks, fixed.tracks);
    warped += cv::norm(moved.image, fixed.image, cv::NORM_INF) > 0;
  }
  EXPECT_GT(warped, 5);
}

TEST(Dataset, Se3WarpOfADatasetWithoutItsCameraIsRefusedWithTheFix) {
  const fs::path copy = test::scratch_dir("dataset_nocam");
  fs::copy(built().dir / "ds", copy / "ds", fs::copy_options::recursive);
  nlohmann::json config = nlohmann::json::parse(read_file(copy / "ds" / "dataset.json"));
  for (auto& e : config["episodes"]) e.erase("image_camera");
  write_file_atomic(copy / "ds" / "dataset.json", config.dump());
  const TrackDataset ds = TrackDataset::open(copy / "ds");
  AugmentOptions aug;
  aug.se3 = true;
  aug.random_drop = false;
  std::mt19937_64 rng(1);
  EXPECT_NO_THROW(ds.sample(Split::kTrain, 5, rng, aug)) << "without the warp the camera is not needed";
  aug.se3_warp_image = true;
  try {
    ds.sample(Split::kTrain, 5, rng, aug);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("image_camera"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("rebuild the dataset"), std::string::npos) << e.what();
  }
}
