// A small ResNet over the current image, flattened into tokens.
#include "libcore/policy/image_encoder.hpp"

#include "libcore/nn/init.hpp"

namespace histpol::policy {

ImageEncoder::ImageEncoder(int width, int height, const std::vector<int>& channels, int out_dim)
    : stem(3, channels.at(0), 5, 2, 2), stem_norm(8, channels.at(0)), proj(channels.back(), out_dim) {
  register_module("stem", stem);
  register_module("stem_norm", stem_norm);
  grid_w_ = (width + 1) / 2;
  grid_h_ = (height + 1) / 2;
  for (size_t i = 1; i < channels.size(); ++i) {
    blocks.push_back(std::make_unique<nn::ResNetBlock>(channels[i - 1], channels[i], 2));
    register_module("blocks." + std::to_string(i - 1), *blocks.back());
    grid_w_ = (grid_w_ + 1) / 2;
    grid_h_ = (grid_h_ + 1) / 2;
  }
  register_module("proj", proj);
  register_parameter("pos", pos, nn::init::normal({grid_w_ * grid_h_, out_dim}, 0.0, 0.02));
}

Var ImageEncoder::forward(const Var& image) const {
  Var x = ag::relu(stem_norm.forward(stem.forward(image)));
  for (const auto& block : blocks) x = block->forward(x);
  const int64_t B = x.size(0), C = x.size(1), n = x.size(2) * x.size(3);
  x = ag::transpose(ag::reshape(x, {B, C, n}), 1, 2);  // [B, h*w, C]
  return proj.forward(x) + pos;
}

}  // namespace histpol::policy
