// The episode store: staged writes publish whole episodes, 10,000-frame episodes open lazily,
// metadata round-trips, and damaged stores are reported by validate.
#include "formats/store/store.hpp"

#include <gtest/gtest.h>

#include <chrono>

#include "formats/store/store_validate.hpp"
#include "libcore/base/error.hpp"
#include "tests/formats/test_paths.hpp"

using namespace histpol;
using namespace histpol::store;
namespace fs = std::filesystem;

namespace {

CameraInfo camera() {
  CameraInfo c;
  c.serial = "750612070851";
  c.width = 8;
  c.height = 6;
  c.K << 5, 0, 3.5, 0, 5, 2.5, 0, 0, 1;
  c.fps = 30;
  return c;
}

Manifest make_store(const fs::path& dir) {
  Manifest m;
  m.robot = "sim";
  m.source_format = "sim";
  m.cameras = {camera()};
  ensure_store(dir, m);
  return m;
}

void write_episode(const fs::path& root, const std::string& name, int64_t frames, bool images) {
  EpisodeWriter w(root, name, {"750612070851"});
  std::vector<int64_t> ts;
  std::vector<Pose7> poses;
  std::vector<double> grip;
  for (int64_t i = 0; i < frames; ++i) {
    ts.push_back(1000 + 33 * i);
    Pose7 p;
    p << 0.5, 0.001 * static_cast<double>(i), 0.2, 1, 0, 0, 0;
    poses.push_back(p);
    grip.push_back(0.04);
    if (images) {
      w.write_color("750612070851", i, cv::Mat(6, 8, CV_8UC3, cv::Scalar(10, 20, 30)));
      w.write_depth("750612070851", i, cv::Mat(6, 8, CV_16UC1, cv::Scalar(800)));
    }
  }
  EpisodeMeta m;
  m.name = name;
  m.task = "t";
  m.robot_start_index = 2;
  m.cameras = {camera()};
  w.commit(m, ts, poses, grip, {}, {{"750612070851", ts}});
}

}  // namespace

TEST(Store, TenThousandFrameEpisodeOpensWithoutReadingFrames) {
  const auto dir = test::scratch_dir("store_big");
  const Manifest m = make_store(dir);
  write_episode(dir, "long", 10000, /*images=*/false);
  const auto start = std::chrono::steady_clock::now();
  const Store s = Store::open(dir);
  const Episode ep = s.episode("long");
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(ep.num_frames(), 10000);
  EXPECT_EQ(ep.timestamp_ms(9999), 1000 + 33 * 9999);
  EXPECT_NEAR(ep.tcp_pose(9999)[1], 9.999, 1e-9);
  EXPECT_LT(ms, 200.0) << "opening must not touch the frames (none exist here) nor copy arrays";
  EXPECT_THROW(ep.color("750612070851", 5), Error) << "frames are read on demand, and their absence is an error then";
  EXPECT_THROW(ep.timestamp_ms(10000), Error);
}

TEST(Store, RoundTripsMetadataAndFrames) {
  const auto dir = test::scratch_dir("store_rt");
  const Manifest m = make_store(dir);
  write_episode(dir, "a", 5, true);
  const Store s = Store::open(dir);
  EXPECT_EQ(s.manifest().robot, "sim");
  ASSERT_EQ(s.episode_names(), std::vector<std::string>{"a"});
  const Episode ep = s.episode("a");
  EXPECT_EQ(ep.meta().robot_start_index, 2);
  EXPECT_TRUE(ep.camera("750612070851").K.isApprox(camera().K));
  EXPECT_EQ(ep.depth("750612070851", 4).at<uint16_t>(3, 3), 800);
  EXPECT_TRUE(validate_store(dir, {}).ok());
  // A second source format may not be mixed into the same store.
  Manifest other = m;
  other.source_format = "rh20t";
  EXPECT_THROW(ensure_store(dir, other), Error);
}

TEST(Store, ValidateListsEveryViolation) {
  const auto dir = test::scratch_dir("store_bad");
  const Manifest m = make_store(dir);
  write_episode(dir, "a", 5, true);
  fs::remove(dir / "episodes/a/cam_750612070851/color/000002.png");
  fs::create_directories(dir / "episodes/orphan");
  const auto report = validate_store(dir, {});
  EXPECT_FALSE(report.ok());
  EXPECT_GE(report.violations.size(), 2u);
  bool missing = false, orphan = false;
  for (const auto& v : report.violations) {
    missing |= v.file.find("000002.png") != std::string::npos;
    orphan |= v.file.find("orphan") != std::string::npos;
  }
  EXPECT_TRUE(missing && orphan);
  EXPECT_THROW(Store::open(dir / "nope"), Error);
}
