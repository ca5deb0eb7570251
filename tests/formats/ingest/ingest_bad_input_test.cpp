// Every class of bad input gets a clear error naming the file and the problem; --skip-bad keeps
// the good episodes; a failed episode leaves nothing behind in the store.
#include <gtest/gtest.h>

#include <fstream>

#include "formats/ingest/ingest.hpp"
#include "formats/npy/npy.hpp"
#include "formats/store/store.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "tests/formats/ingest/rise_fixture.hpp"
#include "tests/formats/test_paths.hpp"

using namespace histpol;
namespace fs = std::filesystem;

namespace {

class BadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::scratch_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    fx_.frames = 5;
    fx_.write_calibration(src());
    fx_.write_episode(src(), "ep");
  }
  fs::path src() const { return dir_ / "src"; }
  fs::path ep() const { return fx_.episode_dir(src(), "ep"); }
  fs::path cam() const { return ep() / ("cam_" + fx_.serial); }
  fs::path file(const std::string& sub, int i, const std::string& ext) const {
    return cam() / sub / (std::to_string(fx_.timestamp(i)) + ext);
  }

  // Runs ingest and returns the error; fails the test when ingest succeeds.
  Error expect_error(const std::string& message_part, const std::string& file_part,
                     ingest::IngestOptions o = {}) {
    o.source = src();
    o.out = dir_ / "store";
    o.progress = false;
    try {
      ingest::run_ingest(o);
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(message_part), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(file_part), std::string::npos) << "error must name " << file_part << ": " << e.what();
      EXPECT_TRUE(!fs::exists(dir_ / "store") || store::Store::open(dir_ / "store").episode_names().empty())
          << "a failed episode must not appear in the store";
      return e;
    }
    ADD_FAILURE() << "ingest accepted bad input";
    return Error("none");
  }
  static void truncate(const fs::path& p, size_t keep) {
    const std::string bytes = read_file(p);
    std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes.substr(0, keep);
  }

  fs::path dir_;
  test::RiseFixture fx_;
};

}  // namespace

TEST_F(BadInput, MissingMetadata) {
  fs::remove(ep() / "metadata.json");
  expect_error("missing metadata.json", "metadata.json");
}

TEST_F(BadInput, MissingDepthFolder) {
  fs::remove_all(cam() / "depth");
  expect_error("missing depth folder", "depth");
}

TEST_F(BadInput, TruncatedColourPng) {
  const fs::path png = file("color", 2, ".png");
  truncate(png, static_cast<size_t>(fs::file_size(png) / 2));
  const Error e = expect_error("PNG truncated", png.filename().string());
  EXPECT_EQ(*e.context().frame, fx_.timestamp(2));
}

TEST_F(BadInput, CorruptDepthPngFailsItsCrc) {
  const fs::path png = file("depth", 1, ".png");
  std::string bytes = read_file(png);
  bytes[bytes.size() / 2] ^= 0x40;
  std::ofstream(png, std::ios::binary | std::ios::trunc) << bytes;
  expect_error("CRC", png.filename().string());
}

TEST_F(BadInput, TruncatedNpy) {
  const fs::path npy = file("tcp", 3, ".npy");
  truncate(npy, static_cast<size_t>(fs::file_size(npy) - 8));
  expect_error("truncated", npy.filename().string());
}

TEST_F(BadInput, MismatchedColourAndDepthCounts) {
  fs::remove(file("depth", 4, ".png"));
  expect_error("mismatched frame counts: 5 colour vs 4 depth", "cam_" + fx_.serial);
}

TEST_F(BadInput, NanQuaternion) {
  std::vector<double> pose = {0.5, 0, 0.2, NAN, 0, 1, 0};
  npy::write<double>(file("tcp", 2, ".npy"), {7}, pose);
  expect_error("NaN", file("tcp", 2, ".npy").filename().string());
}

TEST_F(BadInput, NonUnitQuaternion) {
  std::vector<double> pose = {0.5, 0, 0.2, 0, 0, 2, 0};
  npy::write<double>(file("tcp", 1, ".npy"), {7}, pose);
  expect_error("not unit (norm 2", file("tcp", 1, ".npy").filename().string());
}

TEST_F(BadInput, MissingCalibration) {
  fs::remove_all(src() / "calib" / fx_.calib_id);
  expect_error("missing calibration '" + fx_.calib_id + "'", "calib");
}

TEST_F(BadInput, MissingCalibrationFile) {
  fs::remove(src() / "calib" / fx_.calib_id / "extrinsics.npy");
  expect_error("missing calibration file", "extrinsics.npy");
}

TEST_F(BadInput, NonTimestampFileName) {
  std::ofstream(cam() / "color" / "frame_a.png") << "x";
  expect_error("not a millisecond timestamp", "frame_a.png");
}

TEST_F(BadInput, UnknownDepthScaleAndItsOverride) {
  test::RiseFixture odd = fx_;
  odd.serial = "cam0x";
  fs::remove_all(src());
  odd.write_calibration(src());
  odd.write_episode(src(), "ep");
  expect_error("unknown depth scale for camera cam0x", "--depth-scale cam0x=");
  ingest::IngestOptions o;
  o.source = src();
  o.out = dir_ / "store";
  o.progress = false;
  o.depth_scale_overrides["cam0x"] = 1000;
  EXPECT_EQ(ingest::run_ingest(o).episodes_written, 1);
}

TEST_F(BadInput, SkipBadIngestsTheGoodAndListsTheBad) {
  fx_.write_episode(src(), "good_1");
  fx_.write_episode(src(), "good_2");
  fs::remove(file("depth", 4, ".png"));  // breaks "ep"
  ingest::IngestOptions o;
  o.source = src();
  o.out = dir_ / "store";
  o.progress = false;
  o.skip_bad = true;
  const auto s = ingest::run_ingest(o);
  EXPECT_EQ(s.episodes_written, 2);
  ASSERT_EQ(s.bad.size(), 1u);
  EXPECT_EQ(s.bad[0].name, "ep");
  EXPECT_NE(s.bad[0].reason.find("mismatched frame counts"), std::string::npos);
  EXPECT_EQ(store::Store::open(dir_ / "store").episode_names(), (std::vector<std::string>{"good_1", "good_2"}));
}

TEST_F(BadInput, UnpartneredFramesAreDroppedAndReported) {
  fs::remove(file("tcp", 2, ".npy"));  // frame 2 has no TCP sample within 20 ms
  ingest::IngestOptions o;
  o.source = src();
  o.out = dir_ / "store";
  o.progress = false;
  o.sync_tolerance_ms = 20;
  const auto s = ingest::run_ingest(o);
  EXPECT_EQ(s.frames_written, 4);
  EXPECT_EQ(s.dropped.at("no tcp sample within 20 ms"), 1);
  const auto ep = store::Store::open(dir_ / "store").episode("ep");
  EXPECT_EQ(ep.timestamp_ms(2), fx_.timestamp(3)) << "the dropped frame is skipped, not misaligned";
  EXPECT_LT((ep.tcp_pose(2) - fx_.tcp(3)).norm(), 1e-12);
}
