// Ground truth beside a recording, for tracker evaluation and decision labels:
//   GT/<episode>/scene.json         task, seed, camera, object specs, timestamps, decision log,
//                                   robot start frame, per-frame stage, expert choices
//   GT/<episode>/object_poses.npy   float64 (T, N, 7)  xyz + wxyz, base frame
//   GT/<episode>/object_flags.npy   uint8   (T, N)     bit 0 drawn, bit 1 extra (shovel candies)
//   GT/<episode>/robot.npy          float64 (T, 8)     TCP xyz + wxyz, finger gap (m)
//   GT/<episode>/hand.npy           float64 (T, 8)     hand xyz + wxyz, drawn (0/1)
//   GT/<episode>/first_frame_ids.png  uint8 id image of frame 0 (0 scene, 1 + object index,
//                                   253 hand, 254 gripper); masks/<object>.png: 255 on the object
// GroundTruthEpisode re-renders any frame from these files, so the true 3D position and
// visibility of any object surface point is known at every frame.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "libcore/sim/env.hpp"

namespace histpol::sim {

// The first-frame object masks exactly as `sim record` writes them (GT/<episode>/masks/<name>.png):
// one (object name, CV_8UC1 mask: 255 where the global camera sees the object, 0 elsewhere) per
// object, in object-index order, including objects that are hidden (all-zero masks). The deploy
// runtime selects the tracked objects of a live trial with these; env.relevant_objects() gives
// the indices of the task-relevant ones.
// From the current frame of `env` (renders the global camera if this frame has no render yet):
std::vector<std::pair<std::string, cv::Mat>> ground_truth_masks(SimEnv& env);
// From an observation of `env` (its global camera's exact ids), without rendering:
std::vector<std::pair<std::string, cv::Mat>> ground_truth_masks(const Observation& obs, const SimEnv& env);

// Collects the per-frame state of one episode while it runs; write() saves it.
class GroundTruthRecorder {
 public:
  void add_frame(const SimEnv& env, int64_t timestamp_ms);
  void set_first_frame(const RenderBuffers& exact) { first_ids_ = exact.ids.clone(); }
  // `extra` is merged into scene.json (e.g. seed, expert speed, choices).
  void write(const std::filesystem::path& dir, const SimEnv& env, const nlohmann::json& extra) const;

 private:
  std::vector<double> poses_, robot_, hand_;
  std::vector<uint8_t> flags_;
  std::vector<int64_t> timestamps_;
  std::vector<int> stages_;
  std::vector<bool> preload_;
  int num_objects_ = 0;
  cv::Mat first_ids_;
};

class GroundTruthEpisode {
 public:
  static GroundTruthEpisode load(const std::filesystem::path& dir);

  int num_frames() const { return static_cast<int>(timestamps_.size()); }
  int num_objects() const { return static_cast<int>(specs_.size()); }
  const ObjectSpec& object(int i) const { return specs_[i]; }
  int find(const std::string& name) const;  // -1 if absent
  const CameraModel& camera() const { return camera_; }
  int64_t timestamp_ms(int frame) const { return timestamps_[frame]; }
  int robot_start_frame() const { return robot_start_frame_; }
  const nlohmann::json& scene() const { return scene_; }

  Pose object_pose(int frame, int object) const;
  // True position and visibility of an object-frame point at a frame (renders that frame).
  PointState point_state(int frame, int object, const Vec3& p_local);
  // The object and object-frame point seen at pixel (u, v) of a frame, if any.
  std::optional<std::pair<int, Vec3>> locate_pixel(int frame, int u, int v);
  // The true track of one surface point: its state at every frame.
  std::vector<PointState> track(int object, const Vec3& p_local);
  // Up to `count` distinct surface points of `object` visible at `frame`, drawn uniformly from
  // its pixels (as the paper samples query points inside a first-frame mask).
  std::vector<Vec3> sample_surface_points(int frame, int object, int count, uint64_t seed);
  // Names of the task-relevant objects (scene.json "task_objects").
  std::vector<std::string> task_objects() const;
  // The exact render (colour, float depth, ids) of a frame.
  const RenderBuffers& render(int frame);

 private:
  std::filesystem::path dir_;
  nlohmann::json scene_;
  CameraModel camera_;
  std::vector<ObjectSpec> specs_;
  std::vector<std::shared_ptr<const Visual>> visuals_;
  std::vector<int64_t> timestamps_;
  std::vector<double> poses_, robot_, hand_;
  std::vector<uint8_t> flags_;
  int robot_start_frame_ = 0;
  Renderer renderer_;
  RenderBuffers cache_;
  int cache_frame_ = -1;
};

nlohmann::json spec_to_json(const ObjectSpec& spec);
ObjectSpec spec_from_json(const nlohmann::json& j);
nlohmann::json camera_to_json(const CameraModel& cam);
CameraModel camera_from_json(const nlohmann::json& j);

}  // namespace histpol::sim
