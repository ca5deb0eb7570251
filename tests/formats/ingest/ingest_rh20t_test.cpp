// Ingest of the RH20T release layout: mp4 colour, byte-split depth mp4 (with the L515 factor),
// pickled timestamp / transformed dicts, extrinsics recovered from tcp vs tcp_base, and its
// bad-input classes (truncated video, mismatched counts, non-monotonic timestamps).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "formats/ingest/ingest.hpp"
#include "formats/pickle/pickle.hpp"
#include "formats/rise/rise_layout.hpp"
#include "formats/store/store.hpp"
#include "formats/store/store_validate.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "tests/formats/test_paths.hpp"

using namespace histpol;
using pickle::Value;
namespace fs = std::filesystem;

namespace {

constexpr int kW = 64, kH = 36, kFrames = 8;
constexpr int64_t kT0 = 1631270000000, kCalib = 1631269000000;

struct Rh20tFixture {
  std::string serial = "036422060215";
  fs::path root, scene;

  Eigen::Matrix4d T_base_cam() const {
    Pose7 p;
    p << 0.2, -0.6, 0.8, 0.5, 0.5, -0.5, 0.5;
    return pose7_to_matrix(p);
  }
  Pose7 tcp(int i) const {
    Pose7 p;
    p << 0.4 + 0.01 * i, 0.02 * i, 0.3, 0.0, 0.0, 1.0, 0.0;
    return p;
  }
  uint16_t depth_value(int x, int y) const { return static_cast<uint16_t>(3 * 256 + 40 + 2 * x + y); }
  bool l515() const { return serial[0] == 'f'; }

  void write(const fs::path& dir) {
    root = dir / "RH20T_cfg1";
    scene = root / "task_0001_user_0001_scene_0001_cfg_0001";
    // Calibration (RH20T states intrinsics for 1280x720).
    rise::Calibration calib;
    calib.id = std::to_string(kCalib);
    Eigen::Matrix3d K;
    K << 910, 0, 639.5, 0, 910, 359.5, 0, 0, 1;
    calib.K[serial] = K;
    calib.T_cam_marker[serial] = Eigen::Matrix4d::Identity();
    calib.calib_tcp << 0.5, 0, 0.2, 1, 0, 0, 0;
    rise::write_calibration(root, calib);
    const fs::path cam = scene / ("cam_" + serial);
    fs::create_directories(cam);
    fs::create_directories(scene / "transformed");
    nlohmann::json meta = {{"calib", kCalib}, {"finish_time", kT0 + 100 * (kFrames - 2) + 10}, {"rating", 5}};
    std::ofstream(scene / "metadata.json") << meta.dump();

    cv::VideoWriter color(( cam / "color.mp4").string(), cv::VideoWriter::fourcc('a', 'v', 'c', '1'), 10, {kW, kH}, true);
    // Depth goes through lossless RGB H.264 (ffmpeg's libx264rgb -qp 0) so the test can check the
    // byte-plane arithmetic exactly; RH20T's own lossy encoding only adds noise on top of it.
    const std::string cmd = "ffmpeg -v error -y -f rawvideo -pix_fmt gray -s " + std::to_string(kW) + "x" +
                            std::to_string(2 * kH) + " -r 10 -i - -c:v libx264rgb -qp 0 '" + (cam / "depth.mp4").string() + "'";
    FILE* depth = popen(cmd.c_str(), "w");
    ASSERT_TRUE(color.isOpened() && depth != nullptr);
    auto ts_color = Value::list(), ts_depth = Value::list();
    auto tcp_base_list = Value::list(), tcp_cam_list = Value::list();
    auto grip = Value::dict(), joints = Value::dict();
    for (int i = 0; i < kFrames; ++i) {
      cv::Mat c(kH, kW, CV_8UC3, cv::Scalar(40 + 10 * i, 120, 200));
      color.write(c);
      cv::Mat planes(2 * kH, kW, CV_8UC1);
      for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
          const uint16_t d = depth_value(x, y);
          planes.at<uint8_t>(y, x) = static_cast<uint8_t>(d & 255);
          planes.at<uint8_t>(y + kH, x) = static_cast<uint8_t>(d >> 8);
        }
      ASSERT_EQ(fwrite(planes.data, 1, planes.total(), depth), planes.total());
      const int64_t t = kT0 + 100 * i;
      ts_color->items.push_back(Value::of_int(t));
      ts_depth->items.push_back(Value::of_int(t + 3));
      auto entry = [&](const Pose7& p) {
        auto e = Value::dict();
        e->set(Value::of_string("timestamp"), Value::of_int(t + 1));
        e->set(Value::of_string("tcp"), Value::of_doubles({7}, std::vector<double>(p.data(), p.data() + 7)));
        e->set(Value::of_string("robot_ft"), Value::of_doubles({6}, std::vector<double>(6, 0.0)));
        return e;
      };
      tcp_base_list->items.push_back(entry(tcp(i)));
      tcp_cam_list->items.push_back(entry(matrix_to_pose7(rigid_inverse(T_base_cam()) * pose7_to_matrix(tcp(i)))));
      auto g = Value::dict();
      g->set(Value::of_string("gripper_command"), Value::list({Value::of_float(50.0), Value::of_float(10.0), Value::of_int(0)}));
      g->set(Value::of_string("gripper_info"), Value::list({Value::of_float(80.0 - 5 * i), Value::of_float(0), Value::of_int(1)}));
      grip->set(Value::of_int(t + 2), g);
      joints->set(Value::of_int(t - 4), Value::of_doubles({7}, std::vector<double>(7, 0.1 * i)));
    }
    color.release();
    ASSERT_EQ(pclose(depth), 0) << "ffmpeg failed to encode the depth video";
    auto ts = Value::dict();
    ts->set(Value::of_string("color"), ts_color);
    ts->set(Value::of_string("depth"), ts_depth);
    pickle::save_npy(cam / "timestamps.npy", *ts);
    auto keyed = [&](Value::Ptr v) {
      auto d = Value::dict();
      d->set(Value::of_string(serial), v);
      return d;
    };
    pickle::save_npy(scene / "transformed" / "tcp_base.npy", *keyed(tcp_base_list));
    pickle::save_npy(scene / "transformed" / "tcp.npy", *keyed(tcp_cam_list));
    pickle::save_npy(scene / "transformed" / "gripper.npy", *keyed(grip));
    pickle::save_npy(scene / "transformed" / "joint.npy", *keyed(joints));
  }
};

ingest::IngestOptions options_for(const fs::path& src, const fs::path& out) {
  ingest::IngestOptions o;
  o.source = src;
  o.out = out;
  o.progress = false;
  return o;
}

}  // namespace

class IngestRh20t : public ::testing::TestWithParam<std::string> {};

TEST_P(IngestRh20t, DecodesVideosDictsAndExtrinsics) {
  const auto dir = test::scratch_dir("rh20t_" + GetParam());
  Rh20tFixture fx;
  fx.serial = GetParam();
  fx.write(dir);
  const auto s = ingest::run_ingest(options_for(dir / "RH20T_cfg1", dir / "store"));
  EXPECT_EQ(s.format, "rh20t");
  EXPECT_EQ(s.episodes_written, 1);
  EXPECT_EQ(s.frames_written, kFrames - 1);  // the last frame lies after finish_time
  EXPECT_EQ(s.dropped.at("after finish_time"), 1);
  const store::Store st = store::Store::open(dir / "store");
  const store::Episode ep = st.episode("task_0001_user_0001_scene_0001_cfg_0001");
  EXPECT_EQ(ep.meta().task, "task_0001");
  EXPECT_EQ(ep.meta().joints_dim, 7);
  const store::CameraInfo& cam = ep.camera(fx.serial);
  EXPECT_EQ(cam.width, kW);
  EXPECT_NEAR(cam.K(0, 0), 910 * 0.05, 1e-9);  // 1280x720 intrinsics scaled to 64x36
  EXPECT_LT((cam.T_base_cam - fx.T_base_cam()).norm(), 1e-6);
  EXPECT_EQ(cam.depth_scale, fx.l515() ? 4000.0 : 1000.0);
  for (int i = 0; i < kFrames - 1; ++i) {
    EXPECT_LT((ep.tcp_pose(i) - fx.tcp(i)).norm(), 1e-12);
    EXPECT_NEAR(ep.gripper_width_m(i), (80.0 - 5 * i) / 1000.0, 1e-12);
    EXPECT_NEAR(ep.gripper_command_m(i), 0.05, 1e-12) << "gripper_info is the width, gripper_command the command";
    EXPECT_NEAR(ep.joints(i)[3], 0.1 * i, 1e-12);
    const cv::Mat d = ep.depth(fx.serial, i);
    int wrong = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) wrong += d.at<uint16_t>(y, x) != (fx.l515() ? 4 : 1) * fx.depth_value(x, y);
    EXPECT_EQ(wrong, 0) << "d = hi * 256 + lo (x4 for L515), frame " << i;
    const cv::Vec3b c = ep.color(fx.serial, i).at<cv::Vec3b>(kH / 2, kW / 2);
    EXPECT_NEAR(c[0], 40 + 10 * i, 6) << "colour frames stay in order";
  }
  EXPECT_TRUE(store::validate_store(dir / "store", {}).ok());
}

INSTANTIATE_TEST_SUITE_P(D400AndL515, IngestRh20t, ::testing::Values("036422060215", "f0461234"));

TEST(IngestRh20tBad, TruncatedVideoIsNamed) {
  const auto dir = test::scratch_dir("rh20t_trunc");
  Rh20tFixture fx;
  fx.write(dir);
  const fs::path video = fx.scene / ("cam_" + fx.serial) / "color.mp4";
  const std::string bytes = read_file(video);
  std::ofstream(video, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() / 3);
  try {
    ingest::run_ingest(options_for(dir / "RH20T_cfg1", dir / "store"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("color.mp4"), std::string::npos) << e.what();
  }
}

TEST(IngestRh20tBad, MismatchedFrameCountsAndNonMonotonicTimestamps) {
  const auto dir = test::scratch_dir("rh20t_counts");
  Rh20tFixture fx;
  fx.write(dir);
  const fs::path ts_file = fx.scene / ("cam_" + fx.serial) / "timestamps.npy";
  auto ts = pickle::load_npy(ts_file);
  auto color = ts->at("color");
  auto shorter = Value::list(std::vector<Value::Ptr>(color.items.begin(), color.items.end() - 1));
  auto d = Value::dict();
  d->set(Value::of_string("color"), shorter);
  d->set(Value::of_string("depth"), Value::list(ts->at("depth").items));
  pickle::save_npy(ts_file, *d);
  try {
    ingest::run_ingest(options_for(dir / "RH20T_cfg1", dir / "store"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("mismatched frame counts"), std::string::npos) << e.what();
  }
  auto backwards = Value::list(color.items);
  std::swap(backwards->items[2], backwards->items[3]);
  d->set(Value::of_string("color"), backwards);
  pickle::save_npy(ts_file, *d);
  try {
    ingest::run_ingest(options_for(dir / "RH20T_cfg1", dir / "store"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("non-monotonic"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("timestamps.npy"), std::string::npos) << e.what();
  }
}

TEST(IngestRh20tBad, MissingCalibrationIsNamed) {
  const auto dir = test::scratch_dir("rh20t_calib");
  Rh20tFixture fx;
  fx.write(dir);
  fs::remove_all(fx.root / "calib" / std::to_string(kCalib));
  try {
    ingest::run_ingest(options_for(dir / "RH20T_cfg1", dir / "store"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing calibration"), std::string::npos) << e.what();
  }
}
