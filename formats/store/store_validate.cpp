// Store invariants: lengths agree, timestamps increase, poses are finite with unit quaternions,
// gripper and depth are in range, calibration is present and rigid, and every frame file is a
// complete PNG of the camera's size.
#include "formats/store/store_validate.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

#include "formats/image/png_check.hpp"
#include "formats/store/store.hpp"
#include "libcore/base/error.hpp"
#include "libcore/base/progress.hpp"

namespace histpol::store {
namespace fs = std::filesystem;

std::string Violation::to_string() const {
  std::string out = episode.empty() ? "store" : episode;
  out += ": " + message;
  std::string where;
  if (!file.empty()) where += "file " + file;
  if (frame) where += std::string(where.empty() ? "" : ", ") + "frame " + std::to_string(*frame);
  if (!field.empty()) where += std::string(where.empty() ? "" : ", ") + "field " + field;
  if (!where.empty()) out += " [" + where + "]";
  return out;
}

namespace {

class Checker {
 public:
  Checker(const std::string& episode, std::vector<Violation>& out, std::mutex& mutex)
      : episode_(episode), out_(out), mutex_(mutex) {}

  void add(std::string message, std::string file = "", std::optional<int64_t> frame = {}, std::string field = "") {
    std::lock_guard lock(mutex_);
    out_.push_back({episode_, std::move(file), frame, std::move(field), std::move(message)});
  }
  void add(const Error& e) { add(e.message(), e.context().file, e.context().frame, e.context().field); }

 private:
  std::string episode_;
  std::vector<Violation>& out_;
  std::mutex& mutex_;
};

bool is_rigid(const Eigen::Matrix4d& T) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  return T.allFinite() && (R * R.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-4 &&
         std::abs(R.determinant() - 1) < 1e-4 && T.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1));
}

void check_camera(const CameraInfo& c, const std::string& file, Checker& check) {
  if (!(c.K.allFinite() && c.K(0, 0) > 0 && c.K(1, 1) > 0))
    check.add("camera intrinsics missing or invalid", file, {}, c.serial + ".K");
  if (!is_rigid(c.wrist ? c.T_tcp_cam : c.T_base_cam))
    check.add("camera extrinsic is not a rigid transform", file, {}, c.serial + (c.wrist ? ".T_tcp_cam" : ".T_base_cam"));
  if (!(c.depth_scale > 0)) check.add("depth scale must be positive", file, {}, c.serial + ".depth_scale");
  if (c.width <= 0 || c.height <= 0) check.add("camera size missing", file, {}, c.serial + ".width");
}

void check_arrays(const Episode& ep, const ValidateOptions& opt, Checker& check) {
  const int64_t n = ep.num_frames();
  const auto& meta = ep.meta();
  const fs::path dir = ep.dir();
  auto check_shape = [&](const char* file, std::vector<int64_t> expected) {
    try {
      npy::MappedArray a(dir / file);
      if (a.shape() != expected) check.add("array shape does not match num_frames", (dir / file).string());
    } catch (const Error& e) {
      check.add(e);
    }
  };
  check_shape(kTimestampFile, {n});
  check_shape(kTcpPoseFile, {n, 7});
  check_shape(kGripperFile, {n});
  if (meta.joints_dim > 0) check_shape(kJointsFile, {n, meta.joints_dim});
  if (meta.gripper_command) check_shape(kGripperCommandFile, {n});
  if (meta.robot_start_index < 0 || meta.robot_start_index > n)
    check.add("robot_start_index outside [0, num_frames]", (dir / kEpisodeFile).string(), {}, "robot_start_index");
  int64_t previous = 0;
  for (int64_t i = 0; i < n; ++i) {
    const int64_t ts = ep.timestamp_ms(i);
    if (i > 0 && ts <= previous)
      check.add("timestamps are not strictly increasing (" + std::to_string(previous) + " then " + std::to_string(ts) + ")",
                (dir / kTimestampFile).string(), i, "timestamp_ms");
    previous = ts;
    const Pose7 p = ep.tcp_pose(i);
    if (!p.allFinite()) check.add("TCP pose is not finite", (dir / kTcpPoseFile).string(), i, "tcp_pose");
    else if (std::abs(quaternion_norm(p) - 1) > kUnitQuaternionTolerance)
      check.add("TCP quaternion is not unit (norm " + std::to_string(quaternion_norm(p)) + ")",
                (dir / kTcpPoseFile).string(), i, "tcp_pose");
    const double g = ep.gripper_width_m(i);
    if (!std::isfinite(g) || g < 0 || g > opt.max_gripper_m)
      check.add("gripper width " + std::to_string(g) + " m out of range", (dir / kGripperFile).string(), i, "gripper_width_m");
    if (!meta.gripper_command) continue;
    const double c = ep.gripper_command_m(i);
    if (!std::isfinite(c) || c < 0 || c > opt.max_gripper_m)
      check.add("gripper command " + std::to_string(c) + " m out of range", (dir / kGripperCommandFile).string(), i,
                "gripper_command_m");
  }
  for (const auto& c : meta.cameras) {
    const fs::path ts_file = dir / camera_dir(c.serial) / kTimestampFile;
    try {
      npy::MappedArray cam_ts(ts_file);
      if (cam_ts.shape() != std::vector<int64_t>{n}) {
        check.add("camera timestamps disagree with num_frames", ts_file.string());
        continue;
      }
      for (int64_t i = 0; i < n; ++i) {
        const auto gap = std::llabs(static_cast<long long>(cam_ts.at(i)) - ep.timestamp_ms(i));
        if (gap > opt.sync_tolerance_ms)
          check.add("camera frame is " + std::to_string(gap) + " ms from the episode clock", ts_file.string(), i, c.serial);
      }
    } catch (const Error& e) {
      check.add(e);
    }
  }
}

void check_frame(const Episode& ep, const CameraInfo& c, int64_t i, const ValidateOptions& opt, Checker& check) {
  for (const bool depth : {false, true}) {
    const fs::path path = depth ? ep.depth_path(c.serial, i) : ep.color_path(c.serial, i);
    std::string bytes;
    try {
      bytes = read_file(path);
      const std::span data(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
      const image::PngInfo info = image::check_png(data, path.string());
      if (info.width != c.width || info.height != c.height)
        check.add("frame is " + std::to_string(info.width) + "x" + std::to_string(info.height) + ", camera is " +
                      std::to_string(c.width) + "x" + std::to_string(c.height),
                  path.string(), i);
      if (depth && (info.bit_depth != 16 || info.color_type != 0))
        check.add("depth is not 16-bit single-channel (lossless depth required)", path.string(), i);
      if (!depth && (info.bit_depth != 8 || info.channels() < 3)) check.add("colour is not 8-bit RGB", path.string(), i);
      if (!opt.decode_images) continue;
      const cv::Mat img = image::decode_png(data, path.string(), depth);
      if (depth) {
        double max_value = 0;
        cv::minMaxLoc(img, nullptr, &max_value);
        if (max_value / c.depth_scale > opt.max_depth_m)
          check.add("depth " + std::to_string(max_value / c.depth_scale) + " m beyond " + std::to_string(opt.max_depth_m) +
                        " m (wrong depth scale?)",
                    path.string(), i, "depth");
        if (cv::countNonZero(img) == 0) check.add("depth frame has no valid pixels", path.string(), i, "depth");
      }
    } catch (const Error& e) {
      check.add(e.message(), path.string(), i);
    }
  }
}

}  // namespace

ValidateSummary validate_store(const fs::path& root, const ValidateOptions& opt, ProgressBar* progress) {
  const auto start = std::chrono::steady_clock::now();
  ValidateSummary summary;
  std::mutex mutex;
  Checker store_check("", summary.violations, mutex);
  std::optional<Store> store;
  try {
    store.emplace(Store::open(root));
  } catch (const Error& e) {
    store_check.add(e);
    return summary;
  }
  for (const auto& c : store->manifest().cameras) check_camera(c, (root / kManifestFile).string(), store_check);
  const auto names = store->episode_names();
  if (names.empty()) store_check.add("store holds no episodes", (root / kEpisodesDir).string());
  for (const auto& entry : fs::directory_iterator(root / kEpisodesDir)) {
    const std::string name = entry.path().filename().string();
    if (entry.is_directory() && name[0] != '.' && !fs::exists(entry.path() / kEpisodeFile))
      store_check.add("episode directory without episode.json", entry.path().string());
  }
  std::vector<std::unique_ptr<Episode>> episodes;
  int64_t total_frames = 0;
  for (const auto& name : names) {
    Checker check(name, summary.violations, mutex);
    try {
      episodes.push_back(std::make_unique<Episode>(store->episode_dir(name)));
      const Episode& ep = *episodes.back();
      for (const auto& c : ep.meta().cameras) check_camera(c, (ep.dir() / kEpisodeFile).string(), check);
      if (ep.meta().cameras.empty()) check.add("episode has no cameras", (ep.dir() / kEpisodeFile).string());
      check_arrays(ep, opt, check);
      total_frames += ep.num_frames();
    } catch (const Error& e) {
      check.add(e);
    }
  }
  if (progress) progress->set_total(total_frames);
  // Frame checks dominate: spread (episode, frame) pairs over the worker threads.
  std::vector<std::pair<const Episode*, int64_t>> work;
  for (const auto& ep : episodes)
    for (int64_t i = 0; i < ep->num_frames(); ++i) work.emplace_back(ep.get(), i);
  std::atomic<size_t> next{0};
  auto worker = [&] {
    for (size_t k; (k = next++) < work.size();) {
      const auto& [ep, i] = work[k];
      Checker check(ep->meta().name, summary.violations, mutex);
      for (const auto& c : ep->meta().cameras) check_frame(*ep, c, i, opt, check);
      if (progress) progress->add(1);
    }
  };
  std::vector<std::thread> threads;
  for (int t = 1; t < std::max(1, opt.jobs); ++t) threads.emplace_back(worker);
  worker();
  for (auto& t : threads) t.join();
  std::sort(summary.violations.begin(), summary.violations.end(), [](const Violation& a, const Violation& b) {
    return std::tie(a.episode, a.frame, a.file, a.message) < std::tie(b.episode, b.frame, b.file, b.message);
  });
  summary.episodes = static_cast<int>(names.size());
  summary.frames = total_frames;
  summary.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace histpol::store
