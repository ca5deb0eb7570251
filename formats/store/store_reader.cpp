// Lazy, memory-mapped store reading.
#include <algorithm>
#include <opencv2/imgcodecs.hpp>

#include "formats/store/store.hpp"
#include "libcore/base/error.hpp"

namespace histpol::store {
namespace fs = std::filesystem;

namespace {
nlohmann::json read_json(const fs::path& path) {
  try {
    return nlohmann::json::parse(read_file(path));
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(std::string("invalid JSON: ") + e.what(), in_file(path.string()));
  }
}
}  // namespace

Episode::Episode(fs::path dir)
    : dir_(std::move(dir)),
      meta_(episode_from_json(read_json(dir_ / kEpisodeFile), (dir_ / kEpisodeFile).string())),
      timestamps_(dir_ / kTimestampFile),
      tcp_(dir_ / kTcpPoseFile),
      gripper_(dir_ / kGripperFile) {
  if (meta_.joints_dim > 0) joints_.emplace(dir_ / kJointsFile);
  if (meta_.gripper_command) gripper_command_.emplace(dir_ / kGripperCommandFile);
}

void Episode::check_index(int64_t i) const {
  if (i < 0 || i >= meta_.num_frames)
    throw Error("frame index out of range (episode has " + std::to_string(meta_.num_frames) + " frames)",
                ErrorContext{dir_.string(), i, {}, {}});
}

int64_t Episode::timestamp_ms(int64_t i) const {
  check_index(i);
  return static_cast<int64_t>(timestamps_.at(i));
}

Pose7 Episode::tcp_pose(int64_t i) const {
  check_index(i);
  Pose7 p;
  for (int k = 0; k < 7; ++k) p[k] = tcp_.at(i * 7 + k);
  return p;
}

double Episode::gripper_width_m(int64_t i) const {
  check_index(i);
  return gripper_.at(i);
}

double Episode::gripper_command_m(int64_t i) const {
  check_index(i);
  return gripper_command_ ? gripper_command_->at(i) : gripper_.at(i);
}

std::vector<double> Episode::joints(int64_t i) const {
  check_index(i);
  return joints_ ? joints_->row(i) : std::vector<double>{};
}

const CameraInfo& Episode::camera(const std::string& serial) const {
  for (const auto& c : meta_.cameras)
    if (c.serial == serial) return c;
  throw Error("episode has no camera " + serial, ErrorContext{dir_.string(), {}, serial, {}});
}

Eigen::Matrix4d Episode::T_base_cam(const std::string& serial, int64_t i) const {
  const CameraInfo& c = camera(serial);
  return c.wrist ? Eigen::Matrix4d(pose7_to_matrix(tcp_pose(i)) * c.T_tcp_cam) : c.T_base_cam;
}

fs::path Episode::color_path(const std::string& serial, int64_t i) const {
  return dir_ / camera_dir(serial) / "color" / frame_file(i);
}

fs::path Episode::depth_path(const std::string& serial, int64_t i) const {
  return dir_ / camera_dir(serial) / "depth" / frame_file(i);
}

cv::Mat Episode::color(const std::string& serial, int64_t i) const {
  check_index(i);
  cv::Mat img = cv::imread(color_path(serial, i).string(), cv::IMREAD_COLOR);
  if (img.empty()) throw Error("cannot decode colour frame", ErrorContext{color_path(serial, i).string(), i, "color", "run histpol validate"});
  return img;
}

cv::Mat Episode::depth(const std::string& serial, int64_t i) const {
  check_index(i);
  cv::Mat img = cv::imread(depth_path(serial, i).string(), cv::IMREAD_UNCHANGED);
  if (img.empty() || img.type() != CV_16UC1)
    throw Error("cannot decode 16-bit depth frame", ErrorContext{depth_path(serial, i).string(), i, "depth", "run histpol validate"});
  return img;
}

Store Store::open(const fs::path& root) {
  const fs::path manifest = root / kManifestFile;
  if (!fs::exists(manifest))
    throw Error("not an episode store (no manifest.json)", ErrorContext{root.string(), {}, {}, "create one with histpol ingest SRC --out STORE"});
  Store s;
  s.root_ = root;
  s.manifest_ = manifest_from_json(read_json(manifest), manifest.string());
  return s;
}

std::vector<std::string> Store::episode_names() const {
  std::vector<std::string> names;
  const fs::path dir = root_ / kEpisodesDir;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return names;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.' || !entry.is_directory()) continue;
    if (fs::exists(entry.path() / kEpisodeFile)) names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  return names;
}

fs::path Store::episode_dir(const std::string& name) const { return root_ / kEpisodesDir / name; }

Episode Store::episode(const std::string& name) const {
  const fs::path dir = episode_dir(name);
  if (!fs::exists(dir / kEpisodeFile))
    throw Error("no episode named '" + name + "'", ErrorContext{root_.string(), {}, {}, "list episodes with histpol inspect"});
  return Episode(dir);
}

}  // namespace histpol::store
