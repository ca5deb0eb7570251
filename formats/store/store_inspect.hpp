// `histpol inspect`: per-episode statistics and a contact sheet PNG for a person to look at.
#pragma once

#include <filesystem>

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "formats/store/store.hpp"

namespace histpol::store {

struct EpisodeStats {
  std::string name;
  std::string task;
  bool success = true;
  int64_t frames = 0;
  int64_t preloaded_frames = 0;   // before the robot starts
  double duration_s = 0;
  double fps = 0;
  int64_t max_sync_gap_ms = 0;    // largest camera-to-episode-clock offset
  int64_t max_frame_interval_ms = 0;
  int64_t dropped_frames = 0;
  std::vector<std::string> cameras;
};

EpisodeStats episode_stats(const Episode& episode);

struct ContactSheetOptions {
  int columns = 6;        // frames sampled evenly over the episode
  int tile_width = 240;
  std::string camera;     // empty: the episode's first camera
};

// The plot's trace colours (BGR): TCP x, y, z, the measured gripper width, the commanded width.
// The plot is the sheet's bottom kTracePlotHeight rows.
constexpr int kTracePlotHeight = 220;
inline const cv::Scalar kTraceColors[5] = {{40, 40, 220}, {40, 160, 40}, {220, 80, 40}, {20, 20, 20}, {0, 140, 255}};

// Rows: colour frames, colourised depth (turbo, near = red), and a plot of TCP x/y/z and
// gripper width over time (and the commanded width, for episodes that have it) with the sampled
// frames marked. Written atomically as PNG.
void write_contact_sheet(const Episode& episode, const std::filesystem::path& out, const ContactSheetOptions& options);

}  // namespace histpol::store
