// `histpol sim view`: renders one expert episode for a person to look at, as an MP4 (every
// frame) or a PNG contact strip (evenly spaced frames), annotated with frame, stage and decisions.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "libcore/sim/task.hpp"

namespace histpol::sim {

struct ViewOptions {
  std::string task;
  uint64_t seed = 0;
  std::filesystem::path out;      // *.mp4 / *.avi: video; anything else: PNG strip
  int width = 640, height = 480;
  double fps = 10.0;
  int strip_frames = 12;          // PNG strip: how many frames, in rows of four
  bool wrist_camera = false;      // show the wrist view beside the global one
  bool random_decisions = false;
  // The expert's variations and the world's slips, as `sim record` takes them, so the episode a
  // recording made with them can be looked at.
  double handle_grasp_spread_m = 0, approach_offset_m = 0, regrasp_probability = 0, slip_probability = 0;
  int strip_until = -1;           // PNG strip: spread over frames 0..strip_until (-1: the whole episode)
};

struct ViewSummary {
  int frames = 0, preload_frames = 0;
  bool success = false;
  std::vector<DecisionRecord> decisions;
  std::string format;  // "mp4", "avi" or "png"
};

ViewSummary render_view(const ViewOptions& options);

}  // namespace histpol::sim
