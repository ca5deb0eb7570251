// What a source reader produces for one episode: synchronised frames, where each camera's pixels
// come from, and the per-frame low-dimensional data. plan_writer.cpp turns a plan into a store
// episode; the readers never write.
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "formats/ingest/ingest.hpp"
#include "formats/store/store_types.hpp"
#include "libcore/base/pose.hpp"

namespace histpol {
class ProgressBar;
}

namespace histpol::ingest {

struct CameraPlan {
  store::CameraInfo info;
  std::vector<int64_t> timestamp_ms;                // per kept frame: this camera's own time
  // Image layout: one PNG per kept frame.
  std::vector<std::filesystem::path> color_files;
  std::vector<std::filesystem::path> depth_files;
  // Release layout: frame indices into the videos (increasing).
  std::filesystem::path color_video;
  std::filesystem::path depth_video;
  std::vector<int64_t> color_video_index;
  std::vector<int64_t> depth_video_index;
  int64_t color_video_frames = 0;                   // as counted from timestamps.npy
  int64_t depth_video_frames = 0;
  bool depth_times_four = false;                    // RH20T L515 depth factor
};

struct EpisodePlan {
  std::string name;
  std::filesystem::path source;
  store::EpisodeMeta meta;
  std::vector<CameraPlan> cameras;
  std::vector<int64_t> timestamp_ms;                // the episode clock (reference camera)
  std::vector<Pose7> tcp_pose;
  std::vector<double> gripper_width_m;
  std::vector<double> gripper_command_m;            // empty: the source recorded one width
  std::vector<std::vector<double>> joints;
  std::map<std::string, int64_t> dropped;
  std::vector<std::string> notes;
};

struct SourceEpisode {
  std::string name;
  std::filesystem::path dir;
};

// Readers: discover episodes under `root`, and plan one (throwing Error on bad input).
std::vector<SourceEpisode> discover_rise(const std::filesystem::path& root);
EpisodePlan plan_rise(const SourceEpisode& episode, const IngestOptions& options);
std::vector<SourceEpisode> discover_rh20t(const std::filesystem::path& root);
EpisodePlan plan_rh20t(const SourceEpisode& episode, const IngestOptions& options);

// Writes a plan into the store atomically; returns frames written.
int64_t write_plan(const EpisodePlan& plan, const IngestOptions& options, ProgressBar* progress);

// Shared helpers for the readers.
// `root` itself when it is an episode, else every episode folder below it (sorted; calib/ and
// cam_* folders are not searched).
std::vector<SourceEpisode> discover_episodes(const std::filesystem::path& root,
                                             const std::function<bool(const std::filesystem::path&)>& is_episode);
std::filesystem::path find_calib_root(const std::filesystem::path& episode_dir);
int64_t parse_timestamp_stem(const std::filesystem::path& file);
// Scales K when the frames are smaller than the calibration's resolution (e.g. 1280x720 K for
// 640x360 frames); returns a note when it did.
std::string fit_intrinsics(store::CameraInfo& camera);

}  // namespace histpol::ingest
