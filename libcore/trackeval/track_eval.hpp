// Tracker accuracy against the simulator's ground truth.
//
// Each tracked point is identified with a surface point of a simulated object through its
// first-frame pixel (ground truth locates the object and object-frame point seen there); its
// true 3D position and visibility at every frame come from re-rendering that frame.
// Metrics (docs/results.md defines them): the TAPVid-3D APD_3D, OA and 3D-AJ with the
// depth-adaptive thresholds delta * z / sqrt(fx fy), delta in {1, 2, 4, 8, 16} px at a 256-px
// short side and no scale alignment (depth is metric); and the fraction of GT-visible points
// within 1, 2 and 4 cm.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace histpol::trackeval {

struct Counts {
  int64_t frames_points = 0;   // (point, frame) pairs scored
  int64_t gt_visible = 0;
  int64_t within_cm[3] = {0, 0, 0};  // 1, 2, 4 cm, among GT-visible
  int64_t pts_within[5] = {0, 0, 0, 0, 0};  // TAPVid-3D thresholds, among GT-visible
  int64_t true_positive[5] = {0, 0, 0, 0, 0};
  int64_t false_positive[5] = {0, 0, 0, 0, 0};
  int64_t occlusion_correct = 0;
  void add(const Counts& other);
};

struct Metrics {
  double within_1cm = 0, within_2cm = 0, within_4cm = 0;
  double apd_3d = 0, oa = 0, aj_3d = 0;
  int64_t points = 0;
  static Metrics from(const Counts& c);
  nlohmann::json to_json() const;
};

struct EvalOptions {
  std::filesystem::path store;
  std::string variant = "3d";
  std::filesystem::path ground_truth;   // empty: beside each recording
  std::vector<std::string> episodes;
};

struct EvalReport {
  std::map<std::string, Counts> by_task;
  std::map<std::string, Counts> by_object;  // "task/object"
  Counts total;
  int episodes = 0;
  int untracked_points = 0;  // first-frame pixel not on an object (e.g. auto clusters of the scene)
  nlohmann::json to_json() const;
};

EvalReport evaluate_tracks(const EvalOptions& options);

}  // namespace histpol::trackeval
