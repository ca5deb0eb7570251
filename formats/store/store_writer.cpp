// Staged, atomic episode writing and manifest maintenance.
#include <fstream>
#include <mutex>
#include <opencv2/imgcodecs.hpp>

#include "formats/npy/npy.hpp"
#include "formats/store/store.hpp"
#include "libcore/base/error.hpp"

namespace histpol::store {
namespace fs = std::filesystem;

namespace {
std::mutex manifest_mutex;

bool same_camera(const CameraInfo& a, const CameraInfo& b) {
  return a.serial == b.serial && a.width == b.width && a.height == b.height && a.K.isApprox(b.K, 1e-9) &&
         a.wrist == b.wrist && a.T_base_cam.isApprox(b.T_base_cam, 1e-9) && a.T_tcp_cam.isApprox(b.T_tcp_cam, 1e-9) &&
         a.depth_scale == b.depth_scale;
}
}  // namespace

void ensure_store(const fs::path& root, const Manifest& manifest) {
  std::lock_guard lock(manifest_mutex);
  fs::create_directories(root / kEpisodesDir);
  StagedDirectory::remove_stale(root / kEpisodesDir);
  StagedDirectory::remove_stale(root);
  const fs::path path = root / kManifestFile;
  Manifest merged = manifest;
  if (fs::exists(path)) {
    merged = Store::open(root).manifest();
    if (merged.source_format != manifest.source_format && !manifest.source_format.empty())
      throw Error("store holds '" + merged.source_format + "' episodes; refusing to mix in '" + manifest.source_format + "'",
                  ErrorContext{path.string(), {}, "source_format", "ingest into a new --out directory"});
    bool added = false;
    for (const CameraInfo& c : manifest.cameras) {
      bool known = false;
      for (const CameraInfo& m : merged.cameras) known = known || same_camera(m, c);
      if (!known) merged.cameras.push_back(c), added = true;
    }
    if (!added) return;  // nothing new: leave the manifest untouched
  }
  write_file_atomic(path, to_json(merged).dump(2) + "\n");
}

bool episode_exists(const fs::path& root, const std::string& name) {
  return fs::exists(root / kEpisodesDir / name / kEpisodeFile);
}

EpisodeWriter::EpisodeWriter(const fs::path& root, const std::string& name, const std::vector<std::string>& serials)
    : staged_(root / kEpisodesDir / name) {
  for (const std::string& s : serials) {
    fs::create_directories(staged_.path() / camera_dir(s) / "color");
    fs::create_directories(staged_.path() / camera_dir(s) / "depth");
  }
}

void EpisodeWriter::write_bytes(const fs::path& path, std::span<const uint8_t> bytes) {
  // Inside the staging directory plain writes suffice: the whole directory is published at once.
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw Error("cannot write frame (disk full?)", in_file(path.string()));
}

void EpisodeWriter::write_color_png(const std::string& serial, int64_t i, std::span<const uint8_t> png) {
  write_bytes(staged_.path() / camera_dir(serial) / "color" / frame_file(i), png);
}

void EpisodeWriter::write_depth_png(const std::string& serial, int64_t i, std::span<const uint8_t> png) {
  write_bytes(staged_.path() / camera_dir(serial) / "depth" / frame_file(i), png);
}

void EpisodeWriter::write_color(const std::string& serial, int64_t i, const cv::Mat& bgr) {
  std::vector<uint8_t> png;
  cv::imencode(".png", bgr, png);  // OpenCV's PNG speed path (see rise_layout.cpp)
  write_color_png(serial, i, png);
}

void EpisodeWriter::write_depth(const std::string& serial, int64_t i, const cv::Mat& depth_u16) {
  if (depth_u16.type() != CV_16UC1) throw Error("depth must be 16-bit single channel", ErrorContext{"", i, "depth", {}});
  std::vector<uint8_t> png;
  cv::imencode(".png", depth_u16, png);
  write_depth_png(serial, i, png);
}

void EpisodeWriter::commit(EpisodeMeta meta, const std::vector<int64_t>& timestamp_ms, const std::vector<Pose7>& tcp_pose,
                           const std::vector<double>& gripper_width_m, const std::vector<std::vector<double>>& joints,
                           const std::map<std::string, std::vector<int64_t>>& camera_timestamp_ms,
                           const std::vector<double>& gripper_command_m) {
  const auto n = static_cast<int64_t>(timestamp_ms.size());
  if (static_cast<int64_t>(tcp_pose.size()) != n || static_cast<int64_t>(gripper_width_m.size()) != n ||
      (!joints.empty() && static_cast<int64_t>(joints.size()) != n) ||
      (!gripper_command_m.empty() && static_cast<int64_t>(gripper_command_m.size()) != n))
    throw Error("per-frame arrays disagree in length", in_file(staged_.path().string()));
  const fs::path dir = staged_.path();
  npy::write<int64_t>(dir / kTimestampFile, {n}, timestamp_ms);
  std::vector<double> flat;
  flat.reserve(static_cast<size_t>(n) * 7);
  for (const Pose7& p : tcp_pose) flat.insert(flat.end(), p.data(), p.data() + 7);
  npy::write<double>(dir / kTcpPoseFile, {n, 7}, flat);
  npy::write<double>(dir / kGripperFile, {n}, gripper_width_m);
  meta.gripper_command = !gripper_command_m.empty();
  if (meta.gripper_command) npy::write<double>(dir / kGripperCommandFile, {n}, gripper_command_m);
  meta.joints_dim = joints.empty() ? 0 : static_cast<int>(joints[0].size());
  if (!joints.empty()) {
    std::vector<double> jflat;
    for (const auto& row : joints) {
      if (static_cast<int>(row.size()) != meta.joints_dim) throw Error("joint vectors change length", in_file(dir.string()));
      jflat.insert(jflat.end(), row.begin(), row.end());
    }
    npy::write<double>(dir / kJointsFile, {n, meta.joints_dim}, jflat);
  }
  for (const auto& [serial, ts] : camera_timestamp_ms)
    npy::write<int64_t>(dir / camera_dir(serial) / kTimestampFile, {static_cast<int64_t>(ts.size())}, ts);
  meta.num_frames = n;
  write_file_atomic(dir / kEpisodeFile, to_json(meta).dump(2) + "\n");
  staged_.commit();
}

}  // namespace histpol::store
