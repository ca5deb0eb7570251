// `histpol evaluate BUNDLE --dataset DS`: open-loop action error of an exported policy on a
// track dataset's episodes, in physical units. Closed-loop trials (`histpol deploy`) say whether
// a policy succeeds; this says where its predictions already miss before any compounding: per
// step of the action chunk, and at each episode's first sample, where the whole reach towards
// the first object is predicted from the ready pose. Validation episodes measure generalisation
// to layouts the policy never saw; the training split measures fit.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "trainers/src/anchor_probe.hpp"
#include "trainers/src/denoising_probe.hpp"
#include "trainers/src/grasp_targets.hpp"

namespace histpol::trainers {

struct EvaluateOptions {
  std::filesystem::path bundle;
  std::filesystem::path dataset;
  std::string split = "val";           // val | train
  int64_t max_samples = 0;             // 0: every sample of the split (evenly spaced otherwise)
  // Remove the `lag` most recent track frames of every sample (as a tracker running `lag`
  // frames behind would; history never shorter than 1 frame): how much a policy's predictions
  // depend on fresh tracks, the open-loop view of deploy's asynchronous tracking.
  int lag = 0;
  std::string lag_fill;                // not empty: replaces the bundle's track.lag_fill (truncate | hold)
  int threads = 2;
  int batch_size = 32;
  bool progress = true;
  // Diffusion policies: also run the denoising probe (denoising_probe.hpp) on every batch.
  bool denoise = false;
  // Anchored HistACT (policy.act_object_anchors): also run the anchor probe (anchor_probe.hpp)
  // and draw its choice strips to this PNG.
  std::filesystem::path anchors_png;
};

struct ActionError {
  double xyz_m = 0;                    // mean Euclidean TCP position error
  double rotation_deg = 0;             // mean geodesic angle between predicted and target rotations
  double gripper_m = 0;                // mean absolute gripper-width error
  double l1_normalised = 0;            // mean |error| over the 10 normalised dims (the training loss)
};

struct EvaluateResult {
  std::string policy, split;
  int lag = 0;
  std::string lag_fill;
  int64_t samples = 0, episodes = 0;
  ActionError all;                     // every sample, every chunk step
  ActionError first_step;              // chunk step 0 (the action executed next)
  ActionError episode_start;           // each episode's first sample, every chunk step
  std::vector<double> xyz_m_by_step;   // [horizon]: mean position error at chunk step k
  double median_xyz_m = 0;             // median over samples of the chunk-mean position error
  std::vector<DenoiseLevel> denoising; // with EvaluateOptions::denoise
  GraspTargetSummary grasp_targets;    // the demonstrated closings, predicted 2..H-1 frames ahead
  AnchorChoiceSummary anchors;         // with EvaluateOptions::anchors_png (choices empty otherwise)

  nlohmann::json to_json() const;
};

EvaluateResult evaluate_offline(const EvaluateOptions& options);

}  // namespace histpol::trainers
