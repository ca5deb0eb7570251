// The episode store: staged writes publish whole episodes, 10,000-frame episodes open lazily,
// metadata round-trips, and damaged stores are reported by validate.
#include "formats/store/store.hpp"

#include <gtest/gtest.h>

#include <chrono>

#include <opencv2/imgcodecs.hpp>

#include "formats/store/store_inspect.hpp"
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

// `commanded`: also a gripper command trace, 10 mm below the measured width (as while holding).
void write_episode(const fs::path& root, const std::string& name, int64_t frames, bool images, bool commanded = false) {
  EpisodeWriter w(root, name, {"750612070851"});
  std::vector<int64_t> ts;
  std::vector<Pose7> poses;
  std::vector<double> grip, command;
  for (int64_t i = 0; i < frames; ++i) {
    ts.push_back(1000 + 33 * i);
    Pose7 p;
    p << 0.5, 0.001 * static_cast<double>(i), 0.2, 1, 0, 0, 0;
    poses.push_back(p);
    grip.push_back(0.04);
    if (commanded) command.push_back(0.03);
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
  w.commit(m, ts, poses, grip, {}, {{"750612070851", ts}}, command);
}

// Pixels of the contact sheet's plot within 30 levels of `color`: a trace's anti-aliased core row.
int plot_pixels_of(const fs::path& sheet_png, const cv::Scalar& color) {
  const cv::Mat sheet = cv::imread(sheet_png.string(), cv::IMREAD_COLOR);
  EXPECT_GT(sheet.rows, kTracePlotHeight);
  if (sheet.rows <= kTracePlotHeight) return -1;
  const cv::Mat plot = sheet.rowRange(sheet.rows - kTracePlotHeight, sheet.rows);
  cv::Mat near;
  cv::inRange(plot, color - cv::Scalar(30, 30, 30), color + cv::Scalar(30, 30, 30), near);
  return cv::countNonZero(near);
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

TEST(Store, ContactSheetPlotsTheGripperCommandOnlyForEpisodesThatHaveIt) {
  const fs::path dir = test::scratch_dir("contact_sheet");
  make_store(dir);
  write_episode(dir, "commanded", 40, true, true);
  write_episode(dir, "measured_only", 40, true, false);
  const Store store = Store::open(dir);
  const cv::Scalar command_color = kTraceColors[4];
  ContactSheetOptions options;
  options.columns = 4;
  write_contact_sheet(store.episode("commanded"), dir / "commanded.png", options);
  write_contact_sheet(store.episode("measured_only"), dir / "measured_only.png", options);
  // The commanded trace is a line across the plot, and the legend names it.
  EXPECT_GT(plot_pixels_of(dir / "commanded.png", command_color), 4 * 240 / 2);
  EXPECT_EQ(plot_pixels_of(dir / "measured_only.png", command_color), 0);
  EXPECT_GT(plot_pixels_of(dir / "measured_only.png", kTraceColors[3]), 4 * 240 / 2);  // the measured width is drawn in both
}
