// The denoiser of the diffusion action head: Diffusion Policy's ConditionalUnet1D (Chi et al.
// 2023; RISE's head, reference 1.4). A 1-D U-Net over the horizon axis of the noisy action chunk
// [B, action_dim, H]: Conv1d residual blocks with GroupNorm and Mish, each FiLM-conditioned
// (scale and bias) on [step embedding, global condition]; one stride-2 downsampling per level
// but the last, skip connections, and a 1x1 output convolution. One divergence: nn has no
// ConvTranspose1d, so x2 upsampling is a sub-pixel convolution: Conv1d(d, 2d, 3, 1, 1) computes
// the even and odd output positions as two channel blocks, which are interleaved. This contains
// ConvTranspose1d(d, d, 4, 2, 1) (each phase there is a 2-tap filter over the same inputs).
// Parameter names follow the PyTorch module (down_modules.0.0.blocks.0.block.0.weight, ...).
#pragma once

#include <memory>
#include <vector>

#include "libcore/nn/conv.hpp"

namespace histpol::policy {

using ag::Var;

struct UnetOptions {
  int64_t input_dim = 10;         // action channels
  int64_t global_cond_dim = 128;  // the readout token
  std::vector<int64_t> down_dims = {128, 256};
  int64_t kernel = 5;
  int64_t groups = 8;
  int64_t step_embed_dim = 128;
};

// Conv1d -> GroupNorm -> Mish ("block.0", "block.1").
class Conv1dBlock : public nn::Module {
 public:
  Conv1dBlock(int64_t in, int64_t out, int64_t kernel, int64_t groups);
  Var forward(const Var& x) const;

  nn::Conv1d conv;
  nn::GroupNorm norm;
};

// x -> block0 -> FiLM(cond) -> block1, plus a residual (1x1 conv when the width changes).
class ConditionalResidualBlock1D : public nn::Module {
 public:
  ConditionalResidualBlock1D(int64_t in, int64_t out, int64_t cond_dim, int64_t kernel, int64_t groups);
  Var forward(const Var& x, const Var& cond) const;  // x [B, in, L], cond [B, cond_dim] (already Mish-ed)

  Conv1dBlock block0, block1;
  nn::FiLM film;  // "cond_encoder"
  std::unique_ptr<nn::Conv1d> residual_conv;
};

class ConditionalUnet1D : public nn::Module {
 public:
  explicit ConditionalUnet1D(const UnetOptions& options);
  // sample [B, input_dim, L] (the noisy chunk, channels first), timesteps [B] (float, any dtype
  // of `sample`), global_cond [B, global_cond_dim] -> predicted noise [B, input_dim, L].
  Var forward(const Var& sample, const std::vector<int>& timesteps, const Var& global_cond) const;
  const UnetOptions& options() const { return options_; }

  nn::MLP step_mlp;  // "diffusion_step_encoder": Linear(e, 4e) -> Mish -> Linear(4e, e)
  // One resolution: two residual blocks ("0", "1") and an optional resampler ("2.conv").
  struct Level : nn::Module {
    Level(int64_t in, int64_t out, int64_t cond_dim, const UnetOptions& o, int resample_stride);
    ConditionalResidualBlock1D res0, res1;
    std::unique_ptr<nn::Conv1d> resample;  // down: Conv1d(d, d, 3, 2, 1); up: Conv1d(d, 2d, 3, 1, 1), interleaved
  };
  std::vector<std::unique_ptr<Level>> down, up;                      // "down_modules.i", "up_modules.i"
  std::vector<std::unique_ptr<ConditionalResidualBlock1D>> mid;     // "mid_modules.i"
  Conv1dBlock final_block;
  nn::Conv1d final_conv;

 private:
  UnetOptions options_;
};

}  // namespace histpol::policy
