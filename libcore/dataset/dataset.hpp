// Track datasets (`histpol dataset`): the training data of the history-aware policies.
//
// DS/dataset.json                        configuration, normalisation, episode list and split
// DS/episodes/<episode>/actions.npy      F32 [T, 10] TCP xyz + rot6d + gripper at each frame (base)
// DS/episodes/<episode>/gripper_command.npy F32 [T] the width commanded at frame t (stores that keep it)
// DS/episodes/<episode>/tracks.npy       F32 [N, K, T, 3] absolute point tracks (base frame)
// DS/episodes/<episode>/visible.npy      U8  [N, K, T]
// DS/episodes/<episode>/obs_image.npy    U8  [T, H, W, 3] resized BGR frames     (--obs image)
// DS/episodes/<episode>/obs_wrist_image.npy U8 [T, H, W, 3] the wrist camera's, likewise (--wrist-camera)
// DS/episodes/<episode>/cloud.npy        F32 [P, 6] xyz (base) + rgb in [0, 1]   (--obs cloud)
// DS/episodes/<episode>/cloud_offsets.npy I64 [T + 1] frame t's points are rows [o[t], o[t+1])
//
// A sample at frame t (a robot frame, t >= robot_start_index) holds the observation at t, the
// full track history of frames [0, t) including the pre-loaded frames, minus the d most recent
// frames (random drop, d ~ U{0..drop_max}, training only, paper Sec. III-D), the action chunk
// a_t ... a_{t+H-1} with a_t the TCP pose of frame t + 1 and the gripper width commanded at frame
// t, or, for episodes whose store kept no command, the width of frame t + 1 (the last frame is
// repeated past the end), and proprioception (frame t's pose and measured width). The command
// is the label because the measured width stops on a held object: a policy trained on it learns
// to command exactly the object's width, which does not close on it.
#pragma once

#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "formats/npy/npy_mmap.hpp"
#include "libcore/dataset/normalization.hpp"

namespace histpol {
class ProgressBar;
}

namespace histpol::dataset {

// dataset.json's "action": what the cached arrays and the samples' chunks hold.
inline constexpr const char* kActionDescription =
    "xyz (base) + rotation-6D (first two rows of R) + gripper width; a_t = the pose of frame t+1 and the gripper "
    "width commanded at frame t (episodes without gripper_command.npy: the width of frame t+1)";

struct DatasetOptions {
  std::filesystem::path store;
  std::filesystem::path out;
  std::string obs = "image";            // image | cloud
  int image_width = 128, image_height = 96;
  double voxel_m = 0.005;               // cloud voxel size (RISE: 5 mm)
  int cloud_stride_px = 2;
  int horizon = 20;                     // H
  int drop_max = 15;                    // random drop of 0..15 recent track frames
  double val_frac = 0.1;
  uint64_t seed = 0;                    // for the episode split
  std::string tracks = "3d";            // tracks_<variant>.safetensors to use
  std::string camera;                   // default: the track file's camera
  // Image datasets: also cache the episodes' wrist camera, at the same size, as a second image
  // observation (the paper's 2D policies read the wrist camera as an auxiliary input, Sec. IV-A).
  // The tracks and the main image stay on `camera`.
  bool wrist_camera = false;
  Normalization normalization;
  // >= 0: replace the normalisation's workspace box by the demonstrations' TCP range plus this
  // margin (m), per axis (image datasets). The fixed RISE box spans 0.9 x 1.2 x 0.7 m; a task
  // whose TCP stays within ~0.3 m then gets ~3x finer action targets, and the L1 loss weighs
  // position errors accordingly.
  double fit_workspace_margin_m = -1;
  // Leave out the episodes the store marks unsuccessful (EpisodeMeta::success: a RISE or RH20T
  // rating below 2, a simulated demonstration that failed its task), so a policy does not learn
  // from a demonstration that went wrong. The split is drawn over the episodes kept.
  bool successful_only = false;
  bool progress = true;
};

struct DatasetSummary {
  int episodes_train = 0, episodes_val = 0;
  std::vector<std::string> skipped_unsuccessful;  // with successful_only
  int64_t samples_train = 0, samples_val = 0;
  int64_t frames = 0;
  double elapsed_s = 0;
};

DatasetSummary build_dataset(const DatasetOptions& options);

enum class Split { kTrain, kVal };

struct Sample {
  std::string episode;
  int64_t frame = 0;
  int drop = 0;                          // track frames removed
  cv::Mat image;                         // CV_8UC3 (image datasets)
  cv::Mat wrist_image;                   // CV_8UC3, the wrist camera's (datasets built with it)
  std::vector<float> cloud;              // P x 6 (cloud datasets)
  std::vector<float> proprio;            // 10, normalised
  std::vector<float> actions;            // H x 10, normalised
  int num_objects = 0, points_per_object = 0, history = 0;  // N, K, L
  std::vector<float> tracks;             // N x K x L x 3: normalised displacement from frame 0
  std::vector<uint8_t> track_visible;    // N x K x L
  std::vector<float> track_position;     // N x K x 3: position at frame L-1, normalised to the workspace
};

struct AugmentOptions {
  bool random_drop = true;
  // The fraction of training samples that draw a drop at all; the rest keep every frame, so the
  // policy also sees fresh tracks (and the history's length as its clock) in those.
  double drop_probability = 1.0;
  // > 0: every sample, of either split, drops exactly this many newest track frames instead of
  // a random number (a tracker running this far behind; `histpol evaluate --lag`).
  int fixed_drop = 0;
  bool se3 = false;                      // rotation about z and xy translation (clouds, tracks, actions)
  double max_yaw_rad = 0.5236;           // 30 degrees
  double max_shift_m = 0.1;
  // Images: warp the image by the homography the SE(3) transform induces on the plane of the
  // tracked objects (libcore/dataset/image_warp.hpp), so image, tracks and actions agree.
  // Off, the image stays and the policy must take positions from the tracks.
  bool se3_warp_image = false;
  // Images: a random translation by up to this many pixels (edges replicated), DrQ-style. It
  // keeps a from-scratch CNN from memorising a few dozen demonstrations pixel by pixel.
  int image_shift_px = 0;
};

// `image` translated by (dx, dy) pixels, edges replicated (the image-shift augmentation).
cv::Mat shift_image(const cv::Mat& image, int dx, int dy);

class TrackDataset {
 public:
  static TrackDataset open(const std::filesystem::path& dir);
  const nlohmann::json& config() const { return config_; }
  const Normalization& normalization() const { return norm_; }
  int horizon() const { return horizon_; }
  int drop_max() const { return drop_max_; }
  int64_t size(Split split) const;
  // Training samples draw the drop (and augmentation) from `rng`; validation samples never drop
  // (unless augment.fixed_drop says so).
  Sample sample(Split split, int64_t index, std::mt19937_64& rng, const AugmentOptions& augment = {}) const;
  Sample sample_at(const std::string& episode, int64_t frame, int drop) const;
  // How many frames after its episode's first sample the sample `index` of `split` lies (0: the
  // first, whose chunk holds the whole reach from the ready pose).
  int64_t frames_after_start(Split split, int64_t index) const;

 private:
  struct Episode;
  // The (episode, frame) of a sample, or a clear error for an index outside the split.
  const std::pair<int, int64_t>& entry(Split split, int64_t index) const;
  Sample make_sample(const Episode& e, int64_t t, int drop, const Eigen::Matrix4d* T_aug) const;
  std::filesystem::path dir_;
  nlohmann::json config_;
  Normalization norm_;
  int horizon_ = 20, drop_max_ = 15;
  std::string obs_;
  std::vector<std::shared_ptr<Episode>> episodes_;
  std::vector<std::pair<int, int64_t>> train_, val_;  // (episode, frame)
};

}  // namespace histpol::dataset
