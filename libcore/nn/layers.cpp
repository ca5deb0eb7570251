// Basic layers. Initialisations follow PyTorch's defaults so training behaves alike.
#include "libcore/nn/layers.hpp"

#include "libcore/nn/init.hpp"

namespace histpol::nn {

Var activate(const Var& x, Activation activation) {
  switch (activation) {
    case Activation::kRelu: return ag::relu(x);
    case Activation::kGelu: return ag::gelu(x);
    case Activation::kSilu: return ag::silu(x);
    case Activation::kMish: return ag::mish(x);
  }
  return x;
}

Activation parse_activation(const std::string& name) {
  if (name == "relu") return Activation::kRelu;
  if (name == "gelu") return Activation::kGelu;
  if (name == "silu") return Activation::kSilu;
  if (name == "mish") return Activation::kMish;
  throw Error("unknown activation '" + name + "'",
              ErrorContext{{}, {}, "activation", "use relu, gelu, silu or mish"});
}

Var dropout(const Var& x, double p, bool training) {
  if (!training || p == 0) return x;
  return ag::dropout(x, p, ag::next_seed());
}

Linear::Linear(int64_t in_features, int64_t out_features, bool with_bias) {
  register_parameter("weight", weight,
                     init::fan_in_uniform({out_features, in_features}, in_features));
  if (with_bias) register_parameter("bias", bias, init::fan_in_uniform({out_features}, in_features));
}

Var Linear::forward(const Var& x) const { return ag::linear(x, weight, bias); }

MLP::MLP(const std::vector<int64_t>& sizes, Activation activation, bool final_activation)
    : activation_(activation), final_activation_(final_activation) {
  if (sizes.size() < 2) throw Error("MLP needs at least an input and an output size");
  for (size_t i = 0; i + 1 < sizes.size(); ++i) {
    layers.push_back(std::make_unique<Linear>(sizes[i], sizes[i + 1]));
    register_module(std::to_string(2 * i), *layers.back());
  }
}

Var MLP::forward(const Var& x) const {
  Var h = x;
  for (size_t i = 0; i < layers.size(); ++i) {
    h = layers[i]->forward(h);
    if (i + 1 < layers.size() || final_activation_) h = activate(h, activation_);
  }
  return h;
}

LayerNorm::LayerNorm(int64_t dim, double eps, bool affine) : eps_(eps) {
  if (affine) {
    register_parameter("weight", weight, init::constant({dim}, 1.0));
    register_parameter("bias", bias, init::constant({dim}, 0.0));
  }
}

Var LayerNorm::forward(const Var& x) const { return ag::layer_norm(x, weight, bias, eps_); }

GroupNorm::GroupNorm(int64_t groups, int64_t channels, double eps) : groups_(groups), eps_(eps) {
  register_parameter("weight", weight, init::constant({channels}, 1.0));
  register_parameter("bias", bias, init::constant({channels}, 0.0));
}

Var GroupNorm::forward(const Var& x) const {
  return ag::group_norm(x, groups_, weight, bias, eps_);
}

Embedding::Embedding(int64_t num_embeddings, int64_t dim) {
  register_parameter("weight", weight, init::normal({num_embeddings, dim}, 0.0, 1.0));
}

Var Embedding::forward(const Tensor& indices) const { return ag::embedding(weight, indices); }

FiLM::FiLM(int64_t cond_dim, int64_t channels) : linear(cond_dim, 2 * channels), channels_(channels) {
  register_module("linear", linear);
}

Var FiLM::forward(const Var& x, const Var& cond) const {
  if (x.ndim() < 2 || x.size(1) != channels_) {
    throw Error("FiLM: features " + ag::shape_str(x.shape()) + " do not have " +
                std::to_string(channels_) + " channels in dim 1");
  }
  Var gb = linear.forward(cond);  // [N, 2C]
  Shape s{x.size(0), channels_};
  for (int64_t d = 2; d < x.ndim(); ++d) s.push_back(1);  // broadcast over trailing dims
  Var gamma = ag::reshape(ag::slice(gb, 1, 0, channels_), s);
  Var beta = ag::reshape(ag::slice(gb, 1, channels_, 2 * channels_), s);
  return x * gamma + beta;
}

}  // namespace histpol::nn
