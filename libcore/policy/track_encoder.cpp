// The track encoder: patch MLP, temporal position, query cross-attention, FFN.
#include "libcore/policy/track_encoder.hpp"

#include "libcore/base/error.hpp"
#include "libcore/nn/positional.hpp"

namespace histpol::policy {

TrackEncoder::TrackEncoder(const TrackEncoderConfig& c)
    : patch_mlp({3 * c.patch, c.dim, c.dim}, nn::Activation::kGelu),
      pool(c.dim, c.heads),
      norm_ffn(c.dim),
      ffn({c.dim, c.ffn, c.dim}, nn::Activation::kGelu),
      norm(c.dim),
      config_(c) {
  register_module("patch_mlp", patch_mlp);
  register_module("pool", pool);
  register_module("norm_ffn", norm_ffn);
  register_module("ffn", ffn);
  register_module("norm", norm);
}

Var TrackEncoder::forward(const Var& patches, const ag::Tensor& mask) const {
  if (patches.ndim() != 3 || patches.size(2) != 3 * config_.patch)
    throw Error("TrackEncoder: patches " + ag::shape_str(patches.shape()) + " must be [T, n, " + std::to_string(3 * config_.patch) + "]");
  const int64_t n = patches.size(1);
  Var x = patch_mlp.forward(patches);  // [T, n, dim]
  // The temporal position is the patch index from the start of the history (paper Sec. III-C).
  x = x + Var(nn::sinusoidal_encoding_1d(n, config_.dim, x.dtype()));
  return tail(pool.forward(x, mask));
}

Var TrackEncoder::tail(const Var& pooled) const { return norm.forward(pooled + ffn.forward(norm_ffn.forward(pooled))); }

Var TrackEncoder::object_tokens(const Var& track_tokens, int64_t batch, int64_t objects, int64_t points) {
  const int64_t dim = track_tokens.size(1);
  return ag::mean(ag::reshape(track_tokens, {batch, objects, points, dim}), 2);
}

}  // namespace histpol::policy
