// Convolution modules and the ResNet block.
#include "libcore/nn/conv.hpp"

#include "libcore/nn/init.hpp"

namespace histpol::nn {

Conv1d::Conv1d(int64_t in, int64_t out, int64_t kernel, int64_t stride, int64_t padding,
               bool with_bias)
    : stride_(stride), padding_(padding) {
  register_parameter("weight", weight, init::fan_in_uniform({out, in, kernel}, in * kernel));
  if (with_bias) register_parameter("bias", bias, init::fan_in_uniform({out}, in * kernel));
}

Var Conv1d::forward(const Var& x) const { return ag::conv1d(x, weight, bias, stride_, padding_); }

Conv2d::Conv2d(int64_t in, int64_t out, int64_t kernel, int64_t stride, int64_t padding,
               bool with_bias)
    : stride_(stride), padding_(padding) {
  const int64_t fan_in = in * kernel * kernel;
  register_parameter("weight", weight, init::fan_in_uniform({out, in, kernel, kernel}, fan_in));
  if (with_bias) register_parameter("bias", bias, init::fan_in_uniform({out}, fan_in));
}

Var Conv2d::forward(const Var& x) const { return ag::conv2d(x, weight, bias, stride_, padding_); }
Var Conv2d::forward_channels_last(const Var& x, bool relu) const {
  return ag::conv2d_channels_last(x, weight, bias, stride_, padding_, relu);
}

ResNetBlock::Downsample::Downsample(int64_t in, int64_t out, int64_t stride, int64_t groups)
    : conv(in, out, 1, stride, 0, false), norm(groups, out) {
  register_module("0", conv);
  register_module("1", norm);
}

ResNetBlock::ResNetBlock(int64_t in, int64_t out, int64_t stride, int64_t groups)
    : conv1(in, out, 3, stride, 1, false),
      conv2(out, out, 3, 1, 1, false),
      norm1(groups, out),
      norm2(groups, out) {
  register_module("conv1", conv1);
  register_module("norm1", norm1);
  register_module("conv2", conv2);
  register_module("norm2", norm2);
  if (stride != 1 || in != out) {
    downsample = std::make_unique<Downsample>(in, out, stride, groups);
    register_module("downsample", *downsample);
  }
}

Var ResNetBlock::forward(const Var& x) const {
  Var h = ag::relu(norm1.forward(conv1.forward(x)));
  h = norm2.forward(conv2.forward(h));
  Var skip = downsample ? downsample->norm.forward(downsample->conv.forward(x)) : x;
  return ag::relu(h + skip);
}

}  // namespace histpol::nn
