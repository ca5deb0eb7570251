// Tracker accuracy against the simulator's ground truth.
//
// Each tracked point is identified with a surface point of a simulated object through its
// first-frame pixel (ground truth locates the object and object-frame point seen there); its
// true 3D position and visibility at every frame come from re-rendering that frame.
// Metrics (docs/results.md defines them): the TAPVid-3D APD_3D, OA and 3D-AJ with the
// depth-adaptive thresholds delta * z / sqrt(fx fy), delta in {1, 2, 4, 8, 16} px at a 256-px
// short side and no scale alignment (depth is metric); and the fraction of GT-visible points
// within 1, 2 and 4 cm.
// Containment (the Guess tasks' decision): at the robot's start, does the toy's track end nearest
// the box that truly holds it?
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

// Episodes with a "toy" and at least two "box_*" objects, at the robot's start frame
// (robot_start_index; the last frame when there is none). The toy's tracked position is the mean
// of its K points; the box holding it is the one whose true base-frame xy is nearest the toy's.
struct ContainmentCounts {
  int episodes = 0;
  int toy_in_correct_box = 0;         // the toy's track is nearest (xy) the true position of its box
  int toy_at_correct_box_track = 0;   // ... and nearest the track of that box among the box tracks
  std::vector<std::string> wrong;     // episodes failing toy_in_correct_box
  void add(const ContainmentCounts& other);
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
  std::map<std::string, ContainmentCounts> containment;  // by task; only tasks with a toy and boxes
  nlohmann::json to_json() const;
};

EvalReport evaluate_tracks(const EvalOptions& options);

}  // namespace histpol::trackeval
