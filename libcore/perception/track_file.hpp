// Per-episode track files: STORE/episodes/<episode>/tracks_<variant>.safetensors
//   points       F32 [N, K, T, 3]  robot base frame, metres
//   points_cam   F32 [N, K, T, 3]  the tracking camera's frame
//   visible      U8  [N, K, T]     1 where the point is seen
//   query_px     F32 [N, K, 2]     first-frame pixel (u, v) of each point
//   timestamp_ms I64 [T]
//   metadata: format_version, objects (JSON list of names), tracker (full config JSON),
//             config_hash, camera, robot_start_index
// Python reads it with `safetensors.numpy.load_file`.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace histpol::perception {

struct TrackSet {
  std::vector<std::string> objects;
  int points_per_object = 0;  // K
  int frames = 0;             // T
  std::vector<float> points;      // N*K*T*3
  std::vector<float> points_cam;  // N*K*T*3
  std::vector<uint8_t> visible;   // N*K*T
  std::vector<float> query_px;    // N*K*2
  std::vector<int64_t> timestamp_ms;
  nlohmann::json tracker;         // the resolved configuration
  std::string config_hash;
  std::string camera;
  int64_t robot_start_index = 0;

  size_t index(int n, int k, int t) const {
    return (static_cast<size_t>(n) * points_per_object + static_cast<size_t>(k)) * frames + static_cast<size_t>(t);
  }
  int num_objects() const { return static_cast<int>(objects.size()); }
};

std::filesystem::path track_file_path(const std::filesystem::path& episode_dir, const std::string& variant);
void write_tracks(const std::filesystem::path& path, const TrackSet& tracks);
TrackSet read_tracks(const std::filesystem::path& path);
// The config hash stored in an existing file, or "" when there is none / it is unreadable.
std::string stored_config_hash(const std::filesystem::path& path);

}  // namespace histpol::perception
