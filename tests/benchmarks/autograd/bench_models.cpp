// Benchmark model definitions (see bench_models.hpp).
#include "bench_models.hpp"

#include <random>

namespace histpol::bench {
namespace {

Tensor randn(ag::Shape shape, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> dist(0.0f, 1.0f);
  Tensor t = Tensor::empty(std::move(shape));
  for (int64_t i = 0; i < t.numel(); ++i) t.data<float>()[i] = dist(rng);
  return t;
}

struct Transformer : BenchModel {
  Transformer() : encoder(nn::TransformerLayerOptions{256, 8, 1024, 0.0}, 4) {
    x = Var(randn({32, 64, 256}, 1));
    target = Var(randn({32, 64, 256}, 2));
    description = "transformer encoder 4 x d256 h8 ff1024, [32, 64, 256]";
  }
  nn::Module& module() override { return encoder; }
  Var loss() override { return ag::mse_loss(encoder.forward(x), target); }
  nn::TransformerEncoder encoder;
  Var x, target;
};

struct TrackEncoder : nn::Module {
  TrackEncoder(bool fused)
      : patch_encoder({12, 256, 256}), pool(256, 8), fused_(fused) {
    register_module("patch_encoder", patch_encoder);
    register_module("pool", pool);
    pe = Var(nn::sinusoidal_encoding_1d(75, 256));
  }
  Var forward(const Var& tracks) const {  // [B, N, 300, 3] -> [B, N, 256]
    const int64_t B = tracks.size(0), N = tracks.size(1);
    Var x = patch_encoder.forward(ag::reshape(tracks, {B * N, 75, 12})) + pe;
    Var tokens;
    if (fused_) {
      tokens = pool.forward(x);
    } else {
      Var q = ag::expand(ag::reshape(pool.query, {1, 1, 256}), {B * N, 1, 256});
      tokens = pool.attn.forward(q, x, x);
    }
    return ag::reshape(tokens, {B, N, 256});
  }
  nn::MLP patch_encoder;
  nn::AttentionPool pool;
  Var pe;
  bool fused_;
};

struct TrackEncoderBench : BenchModel {
  explicit TrackEncoderBench(bool fused) : model(fused) {
    tracks = Var(randn({32, 30, 300, 3}, 3));
    target = Var(randn({32, 30, 256}, 4));
    description = std::string("track encoder 32 x 30 tracks x 300 frames, patch 4, d256, ") +
                  (fused ? "fused AttentionPool" : "plain MultiheadAttention");
  }
  nn::Module& module() override { return model; }
  Var loss() override { return ag::mse_loss(model.forward(tracks), target); }
  TrackEncoder model;
  Var tracks, target;
};

struct Cnn : nn::Module {
  Cnn() : c1(3, 32, 3, 2, 1), c2(32, 64, 3, 2, 1), c3(64, 128, 3, 2, 1), c4(128, 256, 3, 2, 1),
          head(256, 64) {
    register_module("0", c1);
    register_module("2", c2);
    register_module("4", c3);
    register_module("6", c4);
    register_module("9", head);
  }
  // The same function either way: channels-last keeps the activations NHWC from the stem to
  // the pooling, with each ReLU fused into its convolution.
  Var forward(const Var& x, bool channels_last) const {
    if (channels_last) {
      Var h = c1.forward_channels_last(ag::to_channels_last(x), true);
      h = c2.forward_channels_last(h, true);
      h = c3.forward_channels_last(h, true);
      h = c4.forward_channels_last(h, true);
      return head.forward(ag::global_avg_pool_channels_last(h));
    }
    Var h = ag::relu(c1.forward(x));
    h = ag::relu(c2.forward(h));
    h = ag::relu(c3.forward(h));
    h = ag::relu(c4.forward(h));
    return head.forward(ag::global_avg_pool(h));
  }
  nn::Conv2d c1, c2, c3, c4;
  nn::Linear head;
};

struct CnnBench : BenchModel {
  explicit CnnBench(bool channels_last) : channels_last(channels_last) {
    img = Var(randn({32, 3, 96, 96}, 5));
    target = Var(randn({32, 64}, 6));
    description = std::string("CNN 4 x conv3x3/2 (3-32-64-128-256), [32, 3, 96, 96], ") +
                  (channels_last ? "channels-last" : "NCHW");
  }
  nn::Module& module() override { return model; }
  Var loss() override { return ag::mse_loss(model.forward(img, channels_last), target); }
  Cnn model;
  Var img, target;
  bool channels_last;
};

}  // namespace

std::unique_ptr<BenchModel> make_transformer() { return std::make_unique<Transformer>(); }
std::unique_ptr<BenchModel> make_track_encoder(bool fused) {
  return std::make_unique<TrackEncoderBench>(fused);
}
std::unique_ptr<BenchModel> make_cnn(bool channels_last) {
  return std::make_unique<CnnBench>(channels_last);
}

}  // namespace histpol::bench
