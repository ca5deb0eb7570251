// `histpol train`: fits a policy to a track dataset (paper Sec. IV-A; RISE's recipe scaled to
// two CPU cores). AdamW with a cosine schedule and linear warm-up, gradient clipping by global
// norm, an EMA of the weights for the diffusion heads, a validation loss, atomic checkpoints,
// and a resume that continues bit-identically: every step's randomness (batch, random drop,
// augmentation, dropout, diffusion noise) is seeded from (seed, step) alone.
//
// RUN/config.json           the resolved policy and training config, and the dataset it used
// RUN/checkpoint.safetensors weights, AdamW moments, EMA, loss log (written every N steps)
// RUN/model.safetensors     the final weights (the EMA for diffusion heads), PyTorch names
// RUN/loss_curve.png        training and validation loss
// RUN/losses.csv            step, train loss, validation loss (empty between validations)
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "libcore/autograd/tensor.hpp"
#include "libcore/dataset/dataset.hpp"
#include "libcore/policy/policy_config.hpp"

namespace histpol::trainers {

struct TrainConfig {
  int64_t steps = 2000;
  int batch_size = 32;
  double lr = 3e-4;
  double min_lr = 3e-6;
  double beta1 = 0.95, beta2 = 0.999;  // RISE
  double weight_decay = 1e-4;
  int64_t warmup_steps = 100;
  double clip_grad_norm = 1.0;
  double ema_decay = 0.999;            // diffusion heads only (with diffusion policy's warm-up)
  int64_t val_every = 200;
  int val_batches = 4;
  int64_t checkpoint_every = 200;
  uint64_t seed = 233;
  int threads = 2;
  bool random_drop = true;             // the paper's async-lag augmentation (Sec. III-D)
  double drop_probability = 1.0;       // fraction of training samples that draw a drop
  // Rotation about z and an xy shift of everything in the base frame (cloud, tracks, TCP poses).
  // An image cannot move with them, so image policies learn to take positions from the tracks.
  bool se3_augment = false;
  double se3_max_shift_m = 0.1;        // RISE: translation U[-0.2, 0.2]; kept inside our workspace
  double se3_max_yaw_deg = 30.0;       // RISE: rotation U[-30, 30] degrees
  // Image policies: warp the image with the SE(3) transform (the plane homography at the
  // objects' height), so that it moves with tracks and actions. Off by default: the results of
  // docs/results.md before 2026-12-22 were trained with the image fixed.
  bool se3_warp_image = false;
  int image_shift_px = 0;              // image policies: random translation by up to N px
  // The share of each batch drawn from the first `start_frames` samples of the episodes (0: every
  // sample alike). An episode's first chunks hold the whole reach from the ready pose to the
  // first object, which a closed-loop reach commits to (evaluate's grasp targets "from the
  // start"), yet they are 1 in 10-20 of its samples.
  double start_fraction = 0;
  int start_frames = 0;                // 0: the horizon
  // Image policies: the probability that a training sample's image tokens are masked out of
  // attention (modality dropout). Those samples must act on proprioception and the object
  // tokens, whose 3D positions generalise across layouts where 45 images do not (swap_hard).
  // Inference always sees the image. Drawn from its own stream, so 0 leaves runs unchanged.
  double image_dropout = 0;

  nlohmann::json to_json() const;
  static TrainConfig from_json(const nlohmann::json& j, const std::string& where = "");
};

// The training samples within `start_frames` (0: the horizon) of their episode's first: the
// pool TrainConfig::start_fraction draws from.
std::vector<int64_t> start_samples(const dataset::TrackDataset& ds, const TrainConfig& c);
// The training batch of `step`: indices uniform over the training split (a start_fraction share
// from `starts`), each sample augmented as the config says. A function of (config, step) only,
// which is what makes --resume bit-identical.
std::vector<dataset::Sample> draw_batch(const dataset::TrackDataset& ds, const TrainConfig& c, const std::vector<int64_t>& starts,
                                        int64_t step);

// The [B] u8 image_dropped mask of `step`'s batch (1 with probability image_dropout), or an
// undefined tensor when image_dropout is 0. A function of (config, step) only, like draw_batch.
ag::Tensor image_dropout_mask(const TrainConfig& c, int64_t step, int64_t batch_size);

struct TrainOptions {
  std::filesystem::path dataset;
  std::filesystem::path out;
  std::string policy = "hist-act";
  // Optional JSON file: {"policy": {PolicyConfig keys}, "train": {TrainConfig keys}}.
  std::filesystem::path config_file;
  TrainConfig train;                   // the defaults the config file's "train" section patches
  nlohmann::json policy_overrides;     // merged last (command-line flags win over the file)
  nlohmann::json train_overrides;      // likewise for TrainConfig keys
  bool resume = false;
  bool progress = true;
  // Stops after this many steps of this invocation (0: run to the end); lets tests interrupt.
  int64_t stop_after = 0;
};

struct TrainSummary {
  int64_t steps = 0;                   // completed optimizer steps
  int64_t resumed_from = 0;
  double train_loss = 0;               // mean over the last 50 steps
  double val_loss = -1;                // last validation loss (-1: no validation split)
  double seconds = 0;
  double steps_per_s = 0;
  int64_t parameters = 0;
  policy::PolicyConfig config;
  std::vector<std::string> warnings;   // config_warnings, also printed to stderr before the first step
};

// Settings that are legal but do nothing, or that measurably hurt, for this policy and dataset.
// Training goes on; each message names the key and what to change.
std::vector<std::string> config_warnings(const policy::PolicyConfig& policy, const TrainConfig& train);

TrainSummary run_training(const TrainOptions& options);

}  // namespace histpol::trainers
