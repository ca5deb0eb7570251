// Datasets with the wrist camera (--wrist-camera): the wrist frames are cached beside the global
// ones exactly as the observation function makes them, augmented by their own image shift and
// never warped, and the option is refused where it cannot apply.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "formats/npy/npy_mmap.hpp"
#include "formats/store/store.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/dataset/dataset.hpp"
#include "libcore/dataset/observation.hpp"
#include "libcore/sim/renderer.hpp"
#include "tests/support/scratch.hpp"
#include "tests/support/wrist_store.hpp"

namespace histpol::dataset {
namespace {
namespace fs = std::filesystem;

DatasetOptions wrist_options(const fs::path& store, const fs::path& out) {
  DatasetOptions d;
  d.store = store;
  d.out = out;
  d.tracks = "ee";
  d.horizon = 8;
  d.drop_max = 3;
  d.val_frac = 0.5;
  d.image_width = 48;
  d.image_height = 36;
  d.wrist_camera = true;
  d.progress = false;
  return d;
}

struct Fixture {
  fs::path root, store, ds;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture out;
    out.root = test::scratch_dir("wrist_dataset");
    out.store = test::wrist_store(out.root, "add_salt", 2);
    out.ds = out.root / "ds";
    build_dataset(wrist_options(out.store, out.ds));
    return out;
  }();
  return f;
}

std::string error_of(const DatasetOptions& o) {
  try {
    build_dataset(o);
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

TEST(WristDataset, CachesTheWristFramesAsTheObservationFunctionMakesThem) {
  const TrackDataset ds = TrackDataset::open(fixture().ds);
  EXPECT_TRUE(ds.config().at("wrist_camera").get<bool>());
  const std::string wrist_serial = sim::default_wrist_camera().serial;
  const store::Store st = store::Store::open(fixture().store);
  for (const auto& e : ds.config().at("episodes")) {
    EXPECT_EQ(e.at("wrist_camera"), wrist_serial);
    EXPECT_NE(e.at("camera"), wrist_serial) << "tracks and the main image stay on the global camera";
    const std::string name = e.at("name");
    const store::Episode ep = st.episode(name);
    const npy::MappedArray cached(fixture().ds / "episodes" / name / "obs_wrist_image.npy");
    EXPECT_EQ(cached.shape(), (std::vector<int64_t>{ep.num_frames(), 36, 48, 3}));
    for (int64_t t : {int64_t{1}, ep.num_frames() / 2, ep.num_frames() - 2}) {
      const Sample s = ds.sample_at(name, t, 0);
      const cv::Mat expected = image_observation(ep.color(wrist_serial, t), 48, 36);
      ASSERT_EQ(s.wrist_image.size(), expected.size());
      EXPECT_EQ(cv::norm(s.wrist_image, expected, cv::NORM_INF), 0) << name << " frame " << t;
      EXPECT_GT(cv::norm(s.wrist_image, s.image, cv::NORM_L1), 0) << "another camera's view";
    }
    // The view from the hand changes as the arm moves.
    EXPECT_GT(cv::norm(ds.sample_at(name, 1, 0).wrist_image, ds.sample_at(name, ep.num_frames() - 2, 0).wrist_image, cv::NORM_L1), 0);
  }
}

TEST(WristDataset, EachImageGetsItsOwnShiftAndTheWristImageIsNeverWarped) {
  const TrackDataset ds = TrackDataset::open(fixture().ds);
  AugmentOptions aug;
  aug.random_drop = false;
  aug.image_shift_px = 3;
  std::mt19937_64 rng(5);
  int wrist_shifted = 0, differently = 0;
  for (int i = 0; i < 20; ++i) {
    const Sample s = ds.sample(Split::kTrain, 10, rng, aug);
    const Sample plain = ds.sample_at(s.episode, s.frame, 0);
    wrist_shifted += cv::norm(s.wrist_image, plain.wrist_image, cv::NORM_INF) > 0;
    // Shifted alike, the two would match their plain images shifted by the same (dx, dy).
    bool same_shift = false;
    for (int dx = -3; dx <= 3; ++dx)
      for (int dy = -3; dy <= 3; ++dy)
        same_shift = same_shift || (cv::norm(s.image, shift_image(plain.image, dx, dy), cv::NORM_INF) == 0 &&
                                    cv::norm(s.wrist_image, shift_image(plain.wrist_image, dx, dy), cv::NORM_INF) == 0);
    differently += !same_shift;
  }
  EXPECT_GT(wrist_shifted, 10) << "most draws of U{-3..3}^2 move the wrist image";
  EXPECT_GT(differently, 10) << "the two images draw their shifts independently";
  // The SE(3) warp moves the global image with the scene; the hand moves with it, so the wrist view stays.
  AugmentOptions se3;
  se3.random_drop = false;
  se3.se3 = true;
  se3.se3_warp_image = true;
  int warped = 0;
  for (int i = 0; i < 10; ++i) {
    const Sample s = ds.sample(Split::kTrain, 10, rng, se3);
    const Sample plain = ds.sample_at(s.episode, s.frame, 0);
    EXPECT_EQ(cv::norm(s.wrist_image, plain.wrist_image, cv::NORM_INF), 0);
    warped += cv::norm(s.image, plain.image, cv::NORM_INF) > 0;
  }
  EXPECT_GT(warped, 5);
}

TEST(WristDataset, IsRefusedForCloudsTheWristAsMainCameraAndStoresWithoutOne) {
  DatasetOptions cloud = wrist_options(fixture().store, fixture().root / "ds_cloud");
  cloud.obs = "cloud";
  EXPECT_NE(error_of(cloud).find("--wrist-camera"), std::string::npos) << error_of(cloud);
  DatasetOptions main_wrist = wrist_options(fixture().store, fixture().root / "ds_main");
  main_wrist.camera = sim::default_wrist_camera().serial;
  EXPECT_NE(error_of(main_wrist).find("main camera is the wrist camera"), std::string::npos) << error_of(main_wrist);
  const fs::path bare_root = test::scratch_dir("wrist_dataset_bare");
  const fs::path bare = test::wrist_store(bare_root, "add_salt", 1, /*wrist=*/false);
  const DatasetOptions none = wrist_options(bare, bare_root / "ds");
  const std::string e = error_of(none);
  EXPECT_NE(e.find("no wrist camera"), std::string::npos) << e;
  EXPECT_NE(e.find("sim record --wrist"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(bare_root / "ds" / "dataset.json")) << "nothing half-written";
  // A dataset.json that claims a wrist image for a cloud dataset is refused on open, not read.
  const fs::path edited = test::scratch_dir("wrist_dataset_edited");
  fs::copy(fixture().ds, edited / "ds", fs::copy_options::recursive);
  nlohmann::json config = nlohmann::json::parse(read_file(edited / "ds" / "dataset.json"));
  config["obs"] = "cloud";
  write_file_atomic(edited / "ds" / "dataset.json", config.dump());
  try {
    TrackDataset::open(edited / "ds");
    FAIL() << "expected an error";
  } catch (const Error& err) {
    EXPECT_NE(std::string(err.what()).find("wrist_camera"), std::string::npos) << err.what();
  }
}

}  // namespace
}  // namespace histpol::dataset
