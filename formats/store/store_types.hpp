// The episode store's metadata: the manifest (cameras and calibration) and per-episode records.
// Their JSON layout is documented in docs/formats.md.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace histpol::store {

constexpr int kSchemaVersion = 1;
constexpr const char* kManifestFile = "manifest.json";
constexpr const char* kEpisodeFile = "episode.json";
constexpr const char* kEpisodesDir = "episodes";

struct CameraInfo {
  std::string serial;
  int width = 0;
  int height = 0;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  // pixels
  // Fixed cameras: T_base_cam. Wrist cameras ride on the TCP: T_tcp_cam, and
  // T_base_cam(t) = T_base_tcp(t) * T_tcp_cam.
  bool wrist = false;
  Eigen::Matrix4d T_base_cam = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d T_tcp_cam = Eigen::Matrix4d::Identity();
  double depth_scale = 1000.0;  // depth_m = stored value / depth_scale
  double fps = 0.0;             // nominal, from the synced timestamps
};

struct Manifest {
  int schema_version = kSchemaVersion;
  std::string robot;                   // e.g. "flexiv-rizon4", "sim"
  std::string source_format;           // "rise", "rh20t", "sim"
  std::string color_encoding = "png";  // see docs/formats.md for the measured choice
  std::vector<CameraInfo> cameras;
};

struct EpisodeMeta {
  std::string name;
  std::string task;
  bool success = true;
  int rating = -1;                 // source rating when present (RH20T: >= 2 is success)
  int64_t finish_time_ms = 0;
  int64_t robot_start_index = 0;   // frames [0, robot_start_index) are pre-loaded memory
  int64_t num_frames = 0;
  int joints_dim = 0;              // 0: no joints.npy
  // gripper_command_m.npy holds the width the gripper was commanded to at each frame, beside the
  // width it measured (a closing gripper stops on the object, short of its command). false:
  // the source recorded one width.
  bool gripper_command = false;
  std::string source;              // source directory, for provenance
  std::string calib_id;
  std::vector<CameraInfo> cameras; // this episode's calibration (copied from its calib folder)
  std::map<std::string, int64_t> dropped_frames;  // reason -> count, during ingest
};

nlohmann::json to_json(const CameraInfo& c);
CameraInfo camera_from_json(const nlohmann::json& j, const std::string& where);
nlohmann::json to_json(const Manifest& m);
Manifest manifest_from_json(const nlohmann::json& j, const std::string& where);
nlohmann::json to_json(const EpisodeMeta& e);
EpisodeMeta episode_from_json(const nlohmann::json& j, const std::string& where);

// Per-frame array file names inside an episode directory.
constexpr const char* kTimestampFile = "timestamp_ms.npy";    // int64 [T]
constexpr const char* kTcpPoseFile = "tcp_pose.npy";          // float64 [T, 7] xyz + wxyz, base frame
constexpr const char* kGripperFile = "gripper_width_m.npy";   // float64 [T]
constexpr const char* kJointsFile = "joints.npy";             // float64 [T, J], optional
constexpr const char* kGripperCommandFile = "gripper_command_m.npy";  // float64 [T], optional: the command issued at frame t
std::string camera_dir(const std::string& serial);            // "cam_<serial>"
std::string frame_file(int64_t index);                        // "000123.png"

}  // namespace histpol::store
