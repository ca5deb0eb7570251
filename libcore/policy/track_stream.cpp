// The track encoder's online-softmax streaming form.
#include "libcore/policy/track_stream.hpp"

#include <cmath>
#include <cstring>
#include <limits>

#include "libcore/nn/positional.hpp"
#include "libcore/policy/batch.hpp"

namespace histpol::policy {

TrackEncoderStream::TrackEncoderStream(const TrackEncoder& e)
    : encoder_(e), dim_(e.pool.attn.embed_dim()), heads_(e.pool.attn.num_heads()), patch_(e.patch_mlp.layers[0]->weight.size(1) / 3) {
  const int64_t d = dim_, dh = d / heads_;
  scale_ = 1.0 / std::sqrt(static_cast<double>(dh));
  const float* w = e.pool.attn.in_proj_weight.data().data<float>();
  const float* b = e.pool.attn.in_proj_bias.defined() ? e.pool.attn.in_proj_bias.data().data<float>() : nullptr;
  const float* query = e.pool.query.data().data<float>();
  std::vector<double> q(static_cast<size_t>(d));
  for (int64_t r = 0; r < d; ++r) {
    double s = b ? b[r] : 0.0;
    for (int64_t c = 0; c < d; ++c) s += static_cast<double>(w[r * d + c]) * query[c];
    q[r] = s;
  }
  u_.assign(static_cast<size_t>(heads_ * d), 0.f);
  for (int64_t h = 0; h < heads_; ++h)
    for (int64_t c = 0; c < d; ++c) {
      double s = 0;
      for (int64_t j = 0; j < dh; ++j) s += q[h * dh + j] * w[(d + h * dh + j) * d + c];
      u_[h * d + c] = static_cast<float>(s);
    }
}

void TrackEncoderStream::reset() {
  tracks_ = committed_ = 0;
  max_.clear();
  sum_.clear();
  acc_.clear();
  last_patch_.clear();
}

ag::Tensor TrackEncoderStream::embed(const float* xyz, int64_t frames, int64_t first, int64_t count) const {
  const int64_t T = tracks_, P = patch_;
  ag::Tensor patches = ag::Tensor::empty({T, count, 3 * P});
  for (int64_t t = 0; t < T; ++t)
    for (int64_t p = 0; p < count; ++p)
      for (int64_t f = 0; f < P; ++f) {
        const int64_t src = std::min((first + p) * P + f, frames - 1);  // the last patch repeats the last frame
        std::memcpy(patches.data<float>() + ((t * count + p) * P + f) * 3, xyz + (t * frames + src) * 3, 3 * sizeof(float));
      }
  ag::NoGradGuard no_grad;
  ag::Var x = encoder_.patch_mlp.forward(ag::Var(patches));  // [T, count, d]
  std::vector<double> positions(static_cast<size_t>(count));
  for (int64_t p = 0; p < count; ++p) positions[p] = static_cast<double>(first + p);
  const ag::Tensor pe = nn::sinusoidal_encoding(ag::Tensor::from_values({count}, positions), dim_);
  return (x + ag::Var(pe.to(ag::DType::kF32))).data();
}

bool TrackEncoderStream::extends_previous(const float* xyz, int64_t T, int64_t frames) const {
  if (committed_ == 0 || T != tracks_ || frames < committed_ * patch_) return false;
  for (int64_t t = 0; t < T; ++t)
    if (std::memcmp(xyz + (t * frames + (committed_ - 1) * patch_) * 3, last_patch_.data() + t * patch_ * 3, patch_ * 3 * sizeof(float)))
      return false;
  return true;
}

ag::Tensor TrackEncoderStream::encode(const float* xyz, int64_t T, int64_t frames, int64_t stable_frames) {
  const int64_t d = dim_, H = heads_, P = patch_, dh = d / H;
  if (!extends_previous(xyz, T, frames)) {
    reset();
    tracks_ = T;
    max_.assign(static_cast<size_t>(T * H), -std::numeric_limits<double>::infinity());
    sum_.assign(static_cast<size_t>(T * H), 0.0);
    acc_.assign(static_cast<size_t>(T * H * d), 0.0);
    last_patch_.assign(static_cast<size_t>(T * P * 3), 0.f);
  }
  auto add = [&](std::vector<double>& mx, std::vector<double>& sm, std::vector<double>& ac, int64_t t, const float* x) {
    for (int64_t h = 0; h < H; ++h) {
      double score = 0;
      for (int64_t c = 0; c < d; ++c) score += static_cast<double>(x[c]) * u_[h * d + c];
      score *= scale_;
      double& m = mx[t * H + h];
      const double m_new = std::max(m, score);
      const double keep = std::exp(m - m_new), w = std::exp(score - m_new);
      m = m_new;
      sm[t * H + h] = sm[t * H + h] * keep + w;
      double* a = ac.data() + (t * H + h) * d;
      for (int64_t c = 0; c < d; ++c) a[c] = a[c] * keep + w * x[c];
    }
  };
  // Commit the newly completed patches of final frames.
  const int64_t complete = (stable_frames < 0 ? frames : std::min(frames, stable_frames)) / P;
  if (complete > committed_) {
    const int64_t count = complete - committed_;
    const ag::Tensor x = embed(xyz, frames, committed_, count);
    for (int64_t t = 0; t < T; ++t)
      for (int64_t p = 0; p < count; ++p) add(max_, sum_, acc_, t, x.data<float>() + (t * count + p) * d);
    committed_ = complete;
    for (int64_t t = 0; t < T; ++t)
      std::memcpy(last_patch_.data() + t * P * 3, xyz + (t * frames + (committed_ - 1) * P) * 3, P * 3 * sizeof(float));
  }
  // The rest (the partial last patch, and patches with frames that are not final) joins a copy
  // of the state.
  std::vector<double> mx = max_, sm = sum_, ac = acc_;
  if (const int64_t rest = num_patches(frames, static_cast<int>(P)) - committed_; rest > 0) {
    const ag::Tensor x = embed(xyz, frames, committed_, rest);
    for (int64_t t = 0; t < T; ++t)
      for (int64_t p = 0; p < rest; ++p) add(mx, sm, ac, t, x.data<float>() + (t * rest + p) * d);
  }
  // Pooled embeddings -> value projection per head (as AttentionPool), then the encoder's tail.
  const float* w = encoder_.pool.attn.in_proj_weight.data().data<float>();
  const float* b = encoder_.pool.attn.in_proj_bias.defined() ? encoder_.pool.attn.in_proj_bias.data().data<float>() : nullptr;
  ag::Tensor v = ag::Tensor::empty({T, d});
  for (int64_t t = 0; t < T; ++t)
    for (int64_t h = 0; h < H; ++h) {
      const double* a = ac.data() + (t * H + h) * d;
      const double inv = 1.0 / sm[t * H + h];
      for (int64_t j = 0; j < dh; ++j) {
        const int64_t row = 2 * d + h * dh + j;
        double s = b ? b[row] : 0.0;
        for (int64_t c = 0; c < d; ++c) s += static_cast<double>(w[row * d + c]) * a[c] * inv;
        v.data<float>()[t * d + h * dh + j] = static_cast<float>(s);
      }
    }
  ag::NoGradGuard no_grad;
  return encoder_.tail(encoder_.pool.attn.out_proj.forward(ag::Var(v))).data();
}

}  // namespace histpol::policy
