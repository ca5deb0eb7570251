// Export bundles (`histpol export RUN --out BUNDLE`): everything the robot runtime needs, and
// nothing from the training machine.
//   BUNDLE/bundle.json        format and version, the policy architecture, normalisation,
//                             horizon, control rate, camera (intrinsics, extrinsics, depth
//                             scale; the wrist camera's too, for a policy that reads one),
//                             observation settings, safety workspace, tracker settings
//                             and tracked objects, provenance, and the weights' size and CRC-32
//   BUNDLE/model.safetensors  the weights under PyTorch-style names (F32)
// load_bundle() refuses a bundle whose manifest is malformed or from another format version,
// whose weights are truncated or corrupt (size, CRC-32, strict safetensors parse), or whose
// tensors do not match the architecture (missing, unexpected or mis-shaped names).
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "libcore/dataset/normalization.hpp"
#include "libcore/perception/point_sampling.hpp"
#include "libcore/perception/point_tracker.hpp"
#include "libcore/policy/policy.hpp"

namespace histpol::policy {

constexpr int kBundleFormatVersion = 1;

struct BundleCamera {
  std::string serial;
  int width = 0, height = 0;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Eigen::Matrix4d T_base_cam = Eigen::Matrix4d::Identity();  // fixed cameras
  Eigen::Matrix4d T_tcp_cam = Eigen::Matrix4d::Identity();   // the wrist camera (rides on the TCP)
  double depth_scale = 1000.0;
};

struct Bundle {
  nlohmann::json manifest;                 // bundle.json as written
  PolicyConfig config;
  dataset::Normalization normalization;
  double control_hz = 10.0;
  std::string obs = "image";
  double voxel_m = 0.005;
  int cloud_stride_px = 2;
  BundleCamera camera;
  BundleCamera wrist_camera;               // config.wrist_camera: the second image's camera; else serial empty
  Eigen::Vector3d workspace_min = Eigen::Vector3d::Zero(), workspace_max = Eigen::Vector3d::Zero();
  std::string task;
  // The longest demonstration's robot phase (pre-loaded frames excluded), in seconds; deploy
  // derives its default trial time limit from it. 0: unknown (bundles exported before it existed).
  double demo_robot_s_max = 0;
  std::vector<std::string> objects;        // tracked objects, in training order
  perception::TrackerOptions tracker;
  perception::SamplingOptions sampling;
  bool oracle_tracks = false;              // trained on ground-truth tracks (tracker "oracle": true)
  std::unique_ptr<Policy> model;           // weights loaded, eval mode
};

struct ExportOptions {
  ExportOptions() = default;
  // The usual call: a run's finished weights into a bundle, every other option at its default.
  ExportOptions(std::filesystem::path run_dir, std::filesystem::path out_dir)
      : run(std::move(run_dir)), out(std::move(out_dir)) {}

  std::filesystem::path run;
  std::filesystem::path out;
  std::filesystem::path weights;           // empty: RUN/model.safetensors (the finished run's)
  double workspace_margin_m = 0.05;        // the safety box: the demonstrations' TCP range + margin
};

struct ExportSummary {
  int64_t parameters = 0;
  uint64_t weight_bytes = 0;
  std::string policy;
};

ExportSummary export_bundle(const ExportOptions& options);
Bundle load_bundle(const std::filesystem::path& dir);
// Replays a bundle with the other track.lag_fill ("truncate" | "hold"; empty: keep the bundle's).
// The weights do not depend on it (docs/policies.md), so deploy and evaluate may override it;
// an unknown value is an error naming `where` (the flag).
void override_lag_fill(Bundle& bundle, const std::string& lag_fill, const std::string& where);
// Replays an ACT-family bundle trained with the CVAE with the other act_latent_inference
// ("zero" | "sample"; empty: keep the bundle's). A bundle without the latent is refused.
void override_act_latent(Bundle& bundle, const std::string& act_latent, const std::string& where);

}  // namespace histpol::policy
