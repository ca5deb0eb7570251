// Recording expert demonstrations in the RISE layout (what `histpol ingest` reads), with ground
// truth beside it. Options in, Summary out:
//   OUT/calib/<calib_id>/{intrinsics,extrinsics,tcp}.npy
//   OUT/train/episode_<k>/{timestamp.txt, metadata.json, cam_<serial>/...}
//   OUT/ground_truth/episode_<k>/...   (ground_truth.hpp)
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "libcore/sim/env.hpp"
#include "libcore/sim/metrics.hpp"

namespace histpol::sim {

struct RecordOptions {
  std::string task;                 // one of task_names()
  int episodes = 50;
  int first_episode = 0;            // records episodes first_episode … first_episode + episodes − 1
  uint64_t seed = 0;                // episode k uses seed + k
  std::filesystem::path out;
  int width = 640, height = 480;
  double fps = 10.0;                // control and recording rate
  bool wrist_camera = false;        // also record cam_043322070878
  bool depth_noise = false;         // realistic depth artefacts (renderer.hpp)
  bool ground_truth = true;
  bool random_decisions = false;    // a chance-level "expert", for evaluation baselines
  double handle_grasp_spread_m = 0; // ExpertOptions::handle_grasp_spread_m
  double approach_offset_m = 0;     // ExpertOptions::approach_offset_m
  double regrasp_probability = 0;   // ExpertOptions::regrasp_probability
  double slip_probability = 0;      // World::slip_probability (the expert retries each slip)
  int threads = 0;                  // 0: twice the cores (episodes run in parallel; output is identical)
  std::function<void(int)> on_episode_done;  // progress hook, called with the episode index
};

struct EpisodeSummary {
  std::string name;
  uint64_t seed = 0;
  int frames = 0, preload_frames = 0;
  bool success = false;
  TrialResult result;
};

struct RecordSummary {
  std::vector<EpisodeSummary> episodes;  // in episode order, from first_episode
  int64_t frames = 0;
  double seconds = 0;
  Metrics metrics;   // of the recorded behaviour (the expert: SR = DA = 100%)
  std::filesystem::path train_dir, ground_truth_dir, calib_dir;
};

RecordSummary record(const RecordOptions& options);

// The calibration id and episode start times are fixed functions of the seed, so recordings
// are byte-identical run to run.
constexpr int64_t kEpochMs = 1700000000000;

}  // namespace histpol::sim
