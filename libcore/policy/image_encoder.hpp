// The image encoder of HistACT / HistDP / ACT / DP: a small ResNet (GroupNorm) whose last
// feature map becomes tokens, each with a learned position embedding. Sized for two CPU cores;
// the stages are configurable (PolicyConfig::cnn_channels).
#pragma once

#include <memory>
#include <vector>

#include "libcore/nn/conv.hpp"

namespace histpol::policy {

using ag::Var;

class ImageEncoder : public nn::Module {
 public:
  // channels: one stride-2 stage each (a 5x5 stem, then ResNet blocks); out_dim: token width.
  ImageEncoder(int width, int height, const std::vector<int>& channels, int out_dim);
  // image [B, 3, H, W] -> tokens [B, h*w, out_dim].
  Var forward(const Var& image) const;
  int64_t num_tokens() const { return grid_w_ * grid_h_; }

  nn::Conv2d stem;
  nn::GroupNorm stem_norm;
  std::vector<std::unique_ptr<nn::ResNetBlock>> blocks;
  nn::Linear proj;
  Var pos;  // [h*w, out_dim]

 private:
  int64_t grid_w_ = 0, grid_h_ = 0;
};

}  // namespace histpol::policy
