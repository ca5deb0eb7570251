// Convolution modules (torch.nn.Conv1d / Conv2d weight layouts) and a small ResNet basic block
// with GroupNorm (batch statistics are a poor fit for small robot-learning batches).
#pragma once

#include <memory>

#include "libcore/nn/layers.hpp"

namespace histpol::nn {

class Conv1d : public Module {
 public:
  Conv1d(int64_t in_channels, int64_t out_channels, int64_t kernel, int64_t stride = 1,
         int64_t padding = 0, bool bias = true);
  Var forward(const Var& x) const;  // [N, C, L]

  Var weight, bias;  // weight [out, in, kernel]

 private:
  int64_t stride_, padding_;
};

class Conv2d : public Module {
 public:
  Conv2d(int64_t in_channels, int64_t out_channels, int64_t kernel, int64_t stride = 1,
         int64_t padding = 0, bool bias = true);
  Var forward(const Var& x) const;  // [N, C, H, W]
  // The same layer on channels-last activations, [N, H, W, C] -> [N, OH, OW, out], with an
  // optional fused ReLU (ag::conv2d_channels_last): a CNN that stays NHWC has no layout
  // transposes between its layers.
  Var forward_channels_last(const Var& x, bool relu = false) const;

  Var weight, bias;  // weight [out, in, kernel, kernel]

 private:
  int64_t stride_, padding_;
};

// torchvision's BasicBlock with GroupNorm: relu(norm2(conv2(relu(norm1(conv1(x))))) + skip(x)).
// The skip is "downsample.0" (1x1 conv) and "downsample.1" (norm) when the shape changes.
class ResNetBlock : public Module {
 public:
  ResNetBlock(int64_t in_channels, int64_t out_channels, int64_t stride = 1, int64_t groups = 8);
  Var forward(const Var& x) const;

  Conv2d conv1, conv2;
  GroupNorm norm1, norm2;

  struct Downsample : Module {
    Downsample(int64_t in, int64_t out, int64_t stride, int64_t groups);
    Conv2d conv;
    GroupNorm norm;
  };
  std::unique_ptr<Downsample> downsample;
};

}  // namespace histpol::nn
