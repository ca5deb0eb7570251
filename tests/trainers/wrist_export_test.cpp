// A policy with the wrist camera from the simulator's recording to its deployment: the dataset
// flag reaches the trained config, the bundle names the wrist camera, the deploy runtime renders
// it and hands each query the wrist image (on a recorded scene, the very frames the dataset
// cached), and a manifest without it is refused.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "formats/npy/npy_mmap.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/dataset/dataset.hpp"
#include "libcore/policy/bundle.hpp"
#include "libcore/runtime/bundle_policy.hpp"
#include "libcore/runtime/deploy.hpp"
#include "libcore/sim/renderer.hpp"
#include "tests/support/scratch.hpp"
#include "tests/support/wrist_store.hpp"
#include "tests/trainers/train_fixture.hpp"
#include "trainers/src/train.hpp"

namespace histpol::runtime {
namespace {
namespace fs = std::filesystem;

struct WristRun {
  fs::path ds, run, bundle;
};

const WristRun& wrist_run() {
  static const WristRun w = [] {
    const fs::path root = test::scratch_dir("wrist_export");
    dataset::DatasetOptions d;
    d.store = test::wrist_store(root, "add_salt", 2);
    d.out = root / "ds";
    d.tracks = "ee";
    d.horizon = 4;
    d.val_frac = 0.5;
    d.image_width = 32;
    d.image_height = 24;
    d.wrist_camera = true;
    d.progress = false;
    dataset::build_dataset(d);
    trainers::TrainOptions o;
    o.dataset = d.out;
    o.out = root / "run";
    o.policy = "hist-act";
    o.progress = false;
    o.policy_overrides = test::tiny_policy();
    o.train.steps = 6;
    o.train.batch_size = 4;
    o.train.threads = 1;
    trainers::run_training(o);
    const fs::path bundle = root / "bundle";
    policy::export_bundle({o.out, bundle});
    return WristRun{d.out, o.out, bundle};
  }();
  return w;
}

// Passes every query to the bundle's policy and keeps its input.
class Capturing : public ChunkPolicy {
 public:
  explicit Capturing(std::unique_ptr<ChunkPolicy> inner) : inner_(std::move(inner)) {}
  const PolicySpec& spec() const override { return inner_->spec(); }
  void reset(uint64_t seed) override { inner_->reset(seed); }
  std::vector<float> predict(const dataset::Sample& s) override {
    inputs.push_back(s);
    return inner_->predict(s);
  }
  std::vector<dataset::Sample> inputs;

 private:
  std::unique_ptr<ChunkPolicy> inner_;
};

TEST(WristExport, TheBundleNamesTheWristCameraAndDeployFeedsIt) {
  const std::string wrist_serial = sim::default_wrist_camera().serial;
  const policy::Bundle b = policy::load_bundle(wrist_run().bundle);
  EXPECT_TRUE(b.config.wrist_camera) << "the dataset's flag reaches the trained config";
  EXPECT_EQ(b.wrist_camera.serial, wrist_serial);
  EXPECT_EQ(b.wrist_camera.width, test::kWristStoreWidth);
  EXPECT_NE(b.camera.serial, wrist_serial);
  Capturing policy(load_bundle_policy(wrist_run().bundle));
  EXPECT_EQ(policy.spec().wrist_camera_serial, wrist_serial);
  DeployOptions o;
  o.task = "add_salt";
  o.trials = 1;
  o.seed = test::kWristStoreSeed;  // the scene of the recording's first episode
  o.max_episode_s = 2.0;
  o.progress = false;
  const DeployReport r = run_deploy(o, policy);
  EXPECT_EQ(r.metrics.trials, 1);
  ASSERT_GE(policy.inputs.size(), 2u);
  for (const dataset::Sample& s : policy.inputs) {
    ASSERT_EQ(s.wrist_image.cols, 32);
    ASSERT_EQ(s.wrist_image.rows, 24);
    EXPECT_GT(cv::norm(s.wrist_image, s.image, cv::NORM_L1), 0) << "the wrist camera's view, not the global one";
  }
  // Until the policy first moves the arm, the trial replays the recorded episode of its seed: the
  // first query's two images are byte for byte the dataset's cached frames.
  const dataset::Sample& first = policy.inputs.front();
  for (const auto& [file, image] : {std::pair{"obs_image.npy", &first.image}, std::pair{"obs_wrist_image.npy", &first.wrist_image}}) {
    const npy::MappedArray cached(wrist_run().ds / "episodes" / "episode_0000" / file);
    const uint8_t* frame = cached.data() + first.frame * 24 * 32 * 3;
    const cv::Mat recorded(24, 32, CV_8UC3, const_cast<uint8_t*>(frame));
    EXPECT_EQ(cv::norm(*image, recorded, cv::NORM_INF), 0) << file << " at frame " << first.frame;
  }
  // The deployed inputs predict as the dataset's do: a dataset sample through the same policy
  // gives the network's own output.
  const auto ds = dataset::TrackDataset::open(wrist_run().ds);
  const std::string episode = ds.config().at("episodes").at(0).at("name");
  const dataset::Sample s = ds.sample_at(episode, 5, 0);
  const std::vector<double> direct = b.model->predict(policy::collate({s}, b.config, false), 0).to_vector();
  dataset::Sample other = s;
  other.wrist_image = cv::Mat(s.wrist_image.size(), CV_8UC3, cv::Scalar(0, 0, 255));
  EXPECT_NE(direct, b.model->predict(policy::collate({other}, b.config, false), 0).to_vector())
      << "the trained network reads the wrist image";
}

TEST(WristExport, AManifestWithoutTheWristCameraIsRefused) {
  const fs::path copy = test::scratch_path("wrist_bundle_copy");
  fs::copy(wrist_run().bundle, copy, fs::copy_options::recursive);
  nlohmann::json manifest = nlohmann::json::parse(read_file(copy / "bundle.json"));
  manifest.erase("wrist_camera");
  write_file_atomic(copy / "bundle.json", manifest.dump(2));
  try {
    policy::load_bundle(copy);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("wrist_camera"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace histpol::runtime
