// The `histpol track` stage: Options in, Summary out. For every episode of a store it selects the
// objects on the first frame (the first pre-loaded frame when there is a pre-loaded segment),
// samples K points per object, tracks them through the whole episode and writes
// tracks_<variant>.safetensors beside the episode (see track_file.hpp).
#pragma once

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "libcore/perception/auto_objects.hpp"
#include "libcore/perception/point_sampling.hpp"
#include "libcore/perception/point_tracker.hpp"

namespace histpol::perception {

enum class ObjectSource { kPrompts, kAuto, kGroundTruth };

struct TrackStageOptions {
  std::filesystem::path store;
  ObjectSource objects = ObjectSource::kGroundTruth;
  std::filesystem::path prompts;          // kPrompts
  std::filesystem::path ground_truth;     // kGroundTruth: GT root; empty = next to each source
  AutoObjectOptions auto_options;
  SamplingOptions sampling;
  TrackerOptions tracker;
  std::string camera;                     // empty: the episode's first fixed camera
  std::string variant;                    // output name; empty = tracker name ("3d", "2d", "ee")
  std::vector<std::string> episodes;      // empty: all
  int jobs = 2;
  bool render = false;                    // PNG strip of the tracks over the frames
  bool force = false;
  bool progress = true;
};

struct TrackStageSummary {
  int episodes_tracked = 0;
  int episodes_skipped = 0;               // already tracked with the same config
  int64_t frames = 0;
  double elapsed_s = 0;
  double tracking_s = 0;                  // time inside the tracker (excludes decoding)
  std::vector<std::string> outputs;
  double frames_per_s() const { return elapsed_s > 0 ? frames / elapsed_s : 0; }
};

TrackStageSummary run_track_stage(const TrackStageOptions& options);

// The resolved configuration recorded in each track file; its hash decides re-use.
nlohmann::json tracker_config_json(const TrackStageOptions& options);
// Its inverse for the tracker and sampling settings (a deploy runtime re-creating the tracker a
// track file was made with). Keys a later tracker version added default to "off" when absent.
TrackerOptions tracker_options_from_json(const nlohmann::json& j);
SamplingOptions sampling_options_from_json(const nlohmann::json& j);

// The folder that holds the ground truth of a store episode recorded by the simulator.
std::filesystem::path ground_truth_dir_for(const std::filesystem::path& gt_root, const std::string& episode_source,
                                           const std::string& episode);

}  // namespace histpol::perception
