// The three models of the autograd benchmark, mirroring scripts/bench_autograd_torch.py layer
// for layer so both sides time the same computation.
#pragma once

#include <memory>
#include <string>

#include "libcore/nn/attention_pool.hpp"
#include "libcore/nn/conv.hpp"
#include "libcore/nn/positional.hpp"
#include "libcore/nn/transformer.hpp"

namespace histpol::bench {

using ag::Tensor;
using ag::Var;

// A model plus fixed inputs: loss() runs the forward pass and returns the scalar loss.
struct BenchModel {
  virtual ~BenchModel() = default;
  virtual nn::Module& module() = 0;
  virtual Var loss() = 0;
  std::string description;
};

// (a) 4-layer post-norm encoder, d 256, 8 heads, ff 1024, no dropout; [32, 64, 256] -> MSE.
std::unique_ptr<BenchModel> make_transformer();
// (b) track encoder: 32 x 30 tracks of 300 frames x 3, patch 4 -> patch MLP (12-256-256),
// temporal sinusoidal encoding, learnable-query cross-attention (8 heads) -> MSE on [32, 30, 256].
// fused = true uses nn::AttentionPool (collapsed K/V algebra); false uses MultiheadAttention.
std::unique_ptr<BenchModel> make_track_encoder(bool fused);
// (c) 4 stride-2 3x3 convs 3-32-64-128-256 + ReLU, global average pool, linear 256 -> 64, MSE,
// on [32, 3, 96, 96].
// channels_last keeps the activations NHWC, each ReLU fused into its convolution; false is the
// NCHW path ("c-nchw": conv2d, then relu).
std::unique_ptr<BenchModel> make_cnn(bool channels_last = true);

}  // namespace histpol::bench
