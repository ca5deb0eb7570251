// Oracle tracks: the true trajectories of a tracker's own query points, from the simulator's
// ground truth. Training and deploying on them bounds what a perfect tracker would give a
// history-aware policy (the paper's Table II asks how tracking quality limits decisions), and
// separates policy failures from tracking failures.
//
// Each query point is identified with an object surface point through its first-frame pixel
// (as track-eval scores it); its position and visibility at every frame are then exact. The
// file keeps the source's query points, objects and tracker settings, plus "oracle": true in
// the tracker config, which export and deploy read: deploy then tracks with the live
// simulator's ground truth instead of the tracker.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace histpol::trackeval {

struct OracleOptions {
  std::filesystem::path store;
  std::string source_variant = "3d";   // whose query points to follow (tracks_<source>.safetensors)
  std::string variant = "gt";          // written as tracks_<variant>.safetensors
  std::filesystem::path ground_truth;  // empty: beside each recording
  std::vector<std::string> episodes;   // empty: all
};

struct OracleSummary {
  int episodes = 0;
  int points = 0;            // query points per episode summed over episodes
  int relocated_points = 0;  // query pixels on no object (mask edge): moved to the object's nearest pixel
};

OracleSummary write_oracle_tracks(const OracleOptions& options);

}  // namespace histpol::trackeval
