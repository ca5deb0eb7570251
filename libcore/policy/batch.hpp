// A training or inference batch: dataset samples collated into tensors, with each track cut
// into patches of P frames (paper Sec. III-C step 2) and padded to the longest in the batch.
#pragma once

#include <vector>

#include "libcore/autograd/tensor.hpp"
#include "libcore/dataset/dataset.hpp"
#include "libcore/policy/policy_config.hpp"

namespace histpol::policy {

using ag::Tensor;

struct Batch {
  int64_t size = 0;                    // B
  uint64_t seed = 0;                   // the step's sampling noise (diffusion timesteps and noise)
  uint64_t episode_seed = 0;           // constant over one rollout's queries (ACT's sampled latent)
  Tensor image;                        // [B, 3, H, W] ImageNet-normalised RGB (image policies)
  Tensor wrist_image;                  // [B, 3, H, W] the wrist camera's, likewise (config.wrist_camera)
  Tensor cloud;                        // [P_total, 6] xyz (base, m) + rgb (cloud policies)
  std::vector<int64_t> cloud_offsets;  // B + 1: sample b's points are rows [o[b], o[b+1])
  Tensor proprio;                      // [B, 10]
  // [B] u8, 1 = that sample's image tokens are masked out of attention (train.image_dropout, a
  // modality dropout); undefined: every sample sees its image, as at inference. Policies without
  // an image encoder (cloud, policy.use_image false) ignore it.
  Tensor image_dropped;
  Tensor actions;                      // [B, H, 10] targets (empty at inference)
  // Tracks (history-aware policies): one row per (sample, object, point).
  Tensor track_patches;                // [B*N*K, n, 3P] displacement patches
  Tensor track_mask;                   // [B*N*K, n] u8, 1 = padding patch
  Tensor object_position;              // [B, N, 3] the object's current position, in [-1, 1]
  // [B, N, K, 3] each point's current position minus its object's (normalised units, times
  // kObjectShapeScale): the object's shape and orientation now (track.object_shape only).
  Tensor object_points;
  // Track tokens computed elsewhere (the deploy runtime's streaming encoder, track_stream.hpp);
  // when defined, the policy uses them instead of encoding track_patches.
  Tensor track_tokens;                 // [B*N*K, track.dim]
};

// The patches of one track of L frames (rows of 3 floats): ceil(L / P) patches, the last one
// padded by repeating the last frame (reference 2.1), written to out[0 .. n*3P).
int64_t num_patches(int64_t frames, int patch);
void patchify_track(const float* frames_xyz, int64_t frames, int patch, float* out);

// Frames of a sample's tracks the policy sees: its history, plus, with track.lag_fill "hold",
// the `drop` newest frames the tracker has not delivered, each repeating the last tracked one.
int64_t seen_frames(const dataset::Sample& sample, const PolicyConfig& config);
// The sample's tracks over its seen_frames, [N*K, seen_frames, 3]: with "hold" the missing
// frames repeat each track's last tracked one. Points into `storage` or into the sample.
const float* seen_tracks(const dataset::Sample& sample, const PolicyConfig& config, std::vector<float>& storage);

// `with_actions` copies the targets (training/validation); inference batches leave them empty.
// `with_track_patches` false leaves the patches out (the caller supplies track_tokens).
Batch collate(const std::vector<dataset::Sample>& samples, const PolicyConfig& config, bool with_actions,
              bool with_track_patches = true);

}  // namespace histpol::policy
