// Ingest of the RISE image layout: values survive exactly (poses, gripper, calibration, pixels),
// the committed sample_data ingests and validates, sources are untouched, and re-runs skip work.
#include <gtest/gtest.h>

#include <fstream>

#include "formats/ingest/ingest.hpp"
#include "formats/store/store.hpp"
#include "formats/store/store_validate.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "tests/formats/ingest/rise_fixture.hpp"
#include "tests/formats/test_paths.hpp"

using namespace histpol;
namespace fs = std::filesystem;

namespace {

ingest::IngestOptions options_for(const fs::path& src, const fs::path& out) {
  ingest::IngestOptions o;
  o.source = src;
  o.out = out;
  o.progress = false;
  return o;
}

// Path -> (size, content hash) for every file under `root`.
std::map<std::string, std::pair<uintmax_t, size_t>> tree_digest(const fs::path& root) {
  std::map<std::string, std::pair<uintmax_t, size_t>> out;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file())
      out[fs::relative(e.path(), root).string()] = {e.file_size(), std::hash<std::string>{}(read_file(e.path()))};
  return out;
}

}  // namespace

TEST(IngestRise, PreservesPosesGripperCalibrationAndPixels) {
  const auto dir = test::scratch_dir("ingest_values");
  test::RiseFixture fx;
  fx.write_calibration(dir / "src");
  fx.write_episode(dir / "src", "ep_a", fx.timestamp(4));
  const auto summary = ingest::run_ingest(options_for(dir / "src", dir / "store"));
  EXPECT_EQ(summary.format, "rise");
  EXPECT_EQ(summary.episodes_written, 1);
  EXPECT_EQ(summary.frames_written, fx.frames);

  const store::Store s = store::Store::open(dir / "store");
  ASSERT_EQ(s.episode_names(), std::vector<std::string>{"ep_a"});
  const store::Episode ep = s.episode("ep_a");
  EXPECT_EQ(ep.meta().robot_start_index, 4);
  EXPECT_EQ(ep.meta().task, "fixture_task");
  const store::CameraInfo& cam = ep.camera(fx.serial);
  EXPECT_TRUE(cam.K.isApprox(fx.K(), 1e-12));
  EXPECT_LT((cam.T_base_cam - fx.T_base_cam()).norm(), 1e-9);
  EXPECT_EQ(cam.depth_scale, 1000.0);
  EXPECT_NEAR(cam.fps, 10.0, 1e-9);
  for (int i = 0; i < fx.frames; ++i) {
    EXPECT_EQ(ep.timestamp_ms(i), fx.timestamp(i));
    EXPECT_LT((ep.tcp_pose(i) - fx.tcp(i)).norm(), 1e-12) << "frame " << i;
    EXPECT_NEAR(ep.gripper_width_m(i), fx.gripper_width_m(i), 1e-12);
    EXPECT_NEAR(ep.gripper_command_m(i), fx.gripper_command_m(i), 1e-12);
    EXPECT_EQ(cv::norm(ep.color(fx.serial, i), fx.color(i), cv::NORM_INF), 0) << "colour must be lossless";
    EXPECT_EQ(cv::norm(ep.depth(fx.serial, i), fx.depth_mm(i), cv::NORM_INF), 0) << "depth must be lossless";
  }
  EXPECT_TRUE(store::validate_store(dir / "store", {}).ok());
}

TEST(IngestRise, SampleDataIngestsAndValidates) {
  const auto dir = test::scratch_dir("ingest_sample");
  const fs::path src = fs::path(HISTPOL_SOURCE_DIR) / "sample_data/rise";
  const auto before = tree_digest(src);
  const auto summary = ingest::run_ingest(options_for(src, dir / "store"));
  EXPECT_EQ(summary.episodes_written, 2);
  EXPECT_EQ(summary.frames_written, 19);
  EXPECT_EQ(summary.dropped.at("after finish_time"), 1);
  ASSERT_EQ(summary.notes.size(), 1u);
  const store::Store s = store::Store::open(dir / "store");
  const store::Episode ep = s.episode("scene_0002");
  EXPECT_EQ(ep.meta().robot_start_index, 3);
  // RISE's intrinsics for 640x480 scaled to the 256x192 frames.
  EXPECT_NEAR(ep.camera("750612070851").K(0, 0), 525.0 * 0.4, 1e-9);
  EXPECT_NEAR(ep.camera("750612070851").K(1, 2), 239.5 * 0.4, 1e-9);
  // The RISE chain with the marker at the base: T_base_cam = inv(T_cam_marker).
  Eigen::Matrix4d T_cam_marker;
  T_cam_marker << 1, 0, 0, 0, 0, -1, 0, 0.1, 0, 0, -1, 1.2, 0, 0, 0, 1;
  EXPECT_LT((ep.camera("750612070851").T_base_cam - rigid_inverse(T_cam_marker)).norm(), 1e-9);
  EXPECT_NEAR(ep.gripper_width_m(0), 0.095, 1e-12);   // permillage 1000
  EXPECT_NEAR(ep.gripper_width_m(9), 0.0285, 1e-12);  // permillage 300
  // RISE's own recordings keep only the command: it stands for the width too.
  EXPECT_FALSE(ep.has_gripper_command());
  EXPECT_EQ(ep.gripper_command_m(9), ep.gripper_width_m(9));
  const auto report = store::validate_store(dir / "store", {});
  EXPECT_TRUE(report.ok()) << (report.violations.empty() ? "" : report.violations[0].to_string());
  EXPECT_EQ(tree_digest(src), before) << "ingest must never modify its source";
}

TEST(IngestRise, RerunSkipsEpisodesAlreadyInTheStore) {
  const auto dir = test::scratch_dir("ingest_rerun");
  test::RiseFixture fx;
  fx.frames = 4;
  fx.write_calibration(dir / "src");
  fx.write_episode(dir / "src", "ep_a");
  EXPECT_EQ(ingest::run_ingest(options_for(dir / "src", dir / "store")).episodes_written, 1);
  fx.write_episode(dir / "src", "ep_b");
  const auto second = ingest::run_ingest(options_for(dir / "src", dir / "store"));
  EXPECT_EQ(second.episodes_written, 1);
  EXPECT_EQ(second.episodes_already_present, 1);
  EXPECT_EQ(store::Store::open(dir / "store").episode_names(), (std::vector<std::string>{"ep_a", "ep_b"}));
}

TEST(IngestRise, CameraSelectionAndOutInsideSourceAreChecked) {
  const auto dir = test::scratch_dir("ingest_camera");
  test::RiseFixture fx;
  fx.frames = 3;
  fx.write_calibration(dir / "src");
  fx.write_episode(dir / "src", "ep_a");
  auto o = options_for(dir / "src", dir / "store");
  o.cameras = {"123"};
  EXPECT_THROW(ingest::run_ingest(o), Error);
  EXPECT_THROW(ingest::run_ingest(options_for(dir / "src", dir / "src" / "store")), Error);
  EXPECT_FALSE(fs::exists(dir / "src" / "store"));
}
