// Building the policy's token sequence from a batch.
#include "libcore/policy/observation_tokens.hpp"

#include <cstring>

#include "libcore/nn/positional.hpp"

namespace histpol::policy {

ObservationTokens::ObservationTokens(const PolicyConfig& c)
    : proprio_proj(c.proprio_dim, c.d_model), token_type(3, c.d_model), config_(c) {
  register_module("proprio_proj", proprio_proj);
  if (c.uses_cloud()) {
    cloud_encoder = std::make_unique<CloudEncoder>(c);
    register_module("cloud_encoder", *cloud_encoder);
  } else if (c.use_image) {
    image_encoder = std::make_unique<ImageEncoder>(c.image_width, c.image_height, c.cnn_channels, c.d_model);
    register_module("image_encoder", *image_encoder);
    if (c.wrist_camera) {
      wrist_image_encoder = std::make_unique<ImageEncoder>(c.image_width, c.image_height, c.cnn_channels, c.d_model);
      register_module("wrist_image_encoder", *wrist_image_encoder);
    }
  }
  if (c.uses_tracks()) {
    track_encoder = std::make_unique<TrackEncoder>(c.track);
    register_module("track_encoder", *track_encoder);
    track_proj = std::make_unique<nn::Linear>(c.track.dim, c.d_model);
    register_module("track_proj", *track_proj);
    if (c.track.object_position) {
      object_pos = std::make_unique<nn::Linear>(3, c.d_model);
      register_module("object_pos", *object_pos);
    }
    if (c.track.object_identity) {
      object_identity = std::make_unique<nn::Embedding>(c.num_objects, c.d_model);
      register_module("object_identity", *object_identity);
    }
    if (c.track.object_shape) {
      object_shape = std::make_unique<ObjectShapeEncoder>(c.track.dim, c.d_model);
      register_module("object_shape", *object_shape);
    }
  }
  register_module("token_type", token_type);
}

ag::Tensor object_position_encoding(const ag::Tensor& positions, int64_t d_model) {
  const int64_t B = positions.size(0), N = positions.size(1);
  std::vector<double> xyz(static_cast<size_t>(B * N * 3));
  for (size_t i = 0; i < xyz.size(); ++i) xyz[i] = positions.data<float>()[i];
  return nn::sinusoidal_encoding_3d_padded(xyz, d_model, kObjectPositionScale, ag::DType::kF32).reshape({B, N, d_model});
}

Var proprio_input(const PolicyConfig& c, const Batch& b) {
  return c.use_proprio ? Var(b.proprio) : Var(ag::Tensor::zeros(b.proprio.shape(), b.proprio.dtype()));
}

ag::Tensor widen_padding(const ag::Tensor& padding, int64_t leading, int64_t trailing) {
  if (!padding.defined()) return padding;
  const int64_t B = padding.size(0), M = padding.size(1), L = leading + M + trailing;
  ag::Tensor out = ag::Tensor::zeros({B, L}, ag::DType::kU8);
  for (int64_t i = 0; i < B; ++i)
    std::memcpy(out.data<uint8_t>() + i * L + leading, padding.data<uint8_t>() + i * M, static_cast<size_t>(M));
  return out;
}

Var ObservationTokens::object_tokens(const Batch& b) const {
  const int64_t B = b.size, N = config_.num_objects, K = config_.points_per_object;
  Var tracks = b.track_tokens.defined() ? Var(b.track_tokens) : track_encoder->forward(Var(b.track_patches), b.track_mask);  // [B*N*K, td]
  Var objects = track_proj->forward(TrackEncoder::object_tokens(tracks, B, N, K));  // [B, N, d]
  if (object_pos) objects = objects + object_pos->forward(Var(b.object_position));
  if (object_pos && config_.track.object_position_encoding == "sinusoidal")
    objects = objects + Var(object_position_encoding(b.object_position, config_.d_model));
  if (object_identity) objects = objects + ag::reshape(object_identity->weight, {1, N, config_.d_model});
  if (object_shape) objects = objects + object_shape->forward(Var(b.object_points));
  return objects;
}

namespace {
// The padding of the image tokens (every part after the proprioception's): all of a sample's
// columns are 1 where image_dropped is, so the transformer attends to none of its image tokens.
ag::Tensor image_padding(const ag::Tensor& image_dropped, const std::vector<Var>& parts) {
  const int64_t B = image_dropped.size(0);
  int64_t M = 0;
  for (size_t i = 1; i < parts.size(); ++i) M += parts[i].size(1);
  ag::Tensor out = ag::Tensor::zeros({B, M}, ag::DType::kU8);
  for (int64_t i = 0; i < B; ++i)
    if (image_dropped.data<uint8_t>()[i]) std::memset(out.data<uint8_t>() + i * M, 1, static_cast<size_t>(M));
  return out;
}
}  // namespace

Tokens ObservationTokens::forward(const Batch& b) const {
  const int64_t B = b.size;
  auto type = [&](int64_t id) { return ag::reshape(ag::slice(token_type.weight, 0, id, id + 1), {1, 1, config_.d_model}); };
  std::vector<Var> parts;
  parts.push_back(ag::reshape(proprio_proj.forward(proprio_input(config_, b)), {B, 1, config_.d_model}) + type(0));
  ag::Tensor obs_padding;
  if (cloud_encoder) {
    auto [cells, padding] = cloud_encoder->forward(b.cloud, b.cloud_offsets);
    parts.push_back(cells + type(1));
    obs_padding = padding;
  } else if (image_encoder) {
    parts.push_back(image_encoder->forward(Var(b.image)) + type(1));
    if (wrist_image_encoder) parts.push_back(wrist_image_encoder->forward(Var(b.wrist_image)) + type(1));
    if (b.image_dropped.defined()) obs_padding = image_padding(b.image_dropped, parts);
  }
  if (track_encoder) parts.push_back(object_tokens(b) + type(2));
  Tokens out;
  out.tokens = ag::concat(parts, 1);
  // Only observation tokens pad (cloud cells, dropped images): after the proprioception, before
  // the objects.
  if (obs_padding.defined()) out.padding = widen_padding(obs_padding, 1, out.tokens.size(1) - 1 - obs_padding.size(1));
  return out;
}

}  // namespace histpol::policy
