// The token sequence every policy's transformer reads (paper Sec. III-D, Fig. 3 left):
//   [proprioception] + [observation tokens: image grid (then the wrist image's grid, with
//   config.wrist_camera) or point-cloud cells] + [N object tokens]
// each with a token-type embedding. Without config.use_image the image grid is left out; with a
// batch's image_dropped, that sample's image tokens are padding (masked from attention). The
// object tokens exist only for the history-aware policies (hist-*); the baselines get the same
// sequence without them.
#pragma once

#include <memory>

#include "libcore/nn/layers.hpp"
#include "libcore/policy/batch.hpp"
#include "libcore/policy/cloud_encoder.hpp"
#include "libcore/policy/image_encoder.hpp"
#include "libcore/policy/object_shape_encoder.hpp"
#include "libcore/policy/track_encoder.hpp"

namespace histpol::policy {

struct Tokens {
  Var tokens;           // [B, L, d_model]
  ag::Tensor padding;   // [B, L] u8, 1 = padding (undefined: no padding)
};

// The sinusoidal object-position encoding's unit: positions are normalised to [-1, 1] over the
// workspace (0.2-0.7 m per axis here), so one unit of 1/100 is 1-3.5 mm and the fastest of its
// frequencies resolves millimetres, as the reference's voxel-unit encoding does (5 mm voxels).
inline constexpr double kObjectPositionScale = 100.0;

// [B, N, 3] normalised object positions -> [B, N, d_model]: the 3D sinusoidal encoding in the
// first d_model / 6 * 6 channels, zeros after (track.object_position_encoding "sinusoidal").
ag::Tensor object_position_encoding(const ag::Tensor& positions, int64_t d_model);

// The proprioception the policy reads: the batch's, or zeros without config.use_proprio.
Var proprio_input(const PolicyConfig& config, const Batch& batch);

// A [B, M] padding mask (1 = padding) widened to [B, leading + M + trailing] by never-padded
// columns before and after it (the tokens around the masked ones). Undefined stays undefined.
ag::Tensor widen_padding(const ag::Tensor& padding, int64_t leading, int64_t trailing);

class ObservationTokens : public nn::Module {
 public:
  explicit ObservationTokens(const PolicyConfig& config);
  Tokens forward(const Batch& batch) const;
  // The object tokens alone, [B, N, d_model] (before the type embedding).
  Var object_tokens(const Batch& batch) const;

  nn::Linear proprio_proj;
  std::unique_ptr<ImageEncoder> image_encoder;
  // Its own weights (as Diffusion Policy gives each camera its own ResNet) and position
  // embedding, which also tells its tokens from the global camera's.
  std::unique_ptr<ImageEncoder> wrist_image_encoder;
  std::unique_ptr<CloudEncoder> cloud_encoder;
  std::unique_ptr<TrackEncoder> track_encoder;
  std::unique_ptr<nn::Linear> track_proj, object_pos;
  std::unique_ptr<nn::Embedding> object_identity;  // one row per object slot (track.object_identity)
  std::unique_ptr<ObjectShapeEncoder> object_shape;  // track.object_shape
  nn::Embedding token_type;  // 0 proprioception, 1 observation, 2 object

 private:
  PolicyConfig config_;
};

}  // namespace histpol::policy
