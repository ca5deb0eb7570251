// Basic layers: Linear, MLP, LayerNorm, GroupNorm, Embedding, FiLM, and the activation choice
// the larger modules share.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "libcore/nn/module.hpp"

namespace histpol::nn {

enum class Activation { kRelu, kGelu, kSilu, kMish };
Var activate(const Var& x, Activation activation);
Activation parse_activation(const std::string& name);  // "relu", "gelu", "silu", "mish"

// y = x W^T + b; weight [out, in], bias [out] (torch.nn.Linear, same init).
class Linear : public Module {
 public:
  Linear(int64_t in_features, int64_t out_features, bool bias = true);
  Var forward(const Var& x) const;

  Var weight, bias;  // bias undefined when disabled
};

// Linear layers with an activation between them. Named like torch.nn.Sequential(Linear, act,
// Linear, ...): "0.weight", "2.weight", ... so the keys match a PyTorch Sequential MLP.
class MLP : public Module {
 public:
  // sizes = {in, hidden..., out}; no activation after the last layer unless final_activation.
  MLP(const std::vector<int64_t>& sizes, Activation activation = Activation::kRelu,
      bool final_activation = false);
  Var forward(const Var& x) const;

  std::vector<std::unique_ptr<Linear>> layers;

 private:
  Activation activation_;
  bool final_activation_;
};

class LayerNorm : public Module {
 public:
  explicit LayerNorm(int64_t dim, double eps = 1e-5, bool affine = true);
  Var forward(const Var& x) const;

  Var weight, bias;

 private:
  double eps_;
};

class GroupNorm : public Module {
 public:
  GroupNorm(int64_t groups, int64_t channels, double eps = 1e-5);
  Var forward(const Var& x) const;

  Var weight, bias;

 private:
  int64_t groups_;
  double eps_;
};

// A lookup table: weight [num_embeddings, dim], initialised N(0, 1) as torch.
class Embedding : public Module {
 public:
  Embedding(int64_t num_embeddings, int64_t dim);
  Var forward(const Tensor& indices) const;

  Var weight;
};

// Feature-wise linear modulation: x * gamma(c) + beta(c), with [gamma, beta] = linear(c).
// x is [N, C, *] (channels second, as conv features) or [N, C]; cond is [N, cond_dim].
class FiLM : public Module {
 public:
  FiLM(int64_t cond_dim, int64_t channels);
  Var forward(const Var& x, const Var& cond) const;

  Linear linear;

 private:
  int64_t channels_;
};

// Dropout that is active only in training mode; draws a fresh seed per call from the
// autograd seed stream (ag::manual_seed), so a seeded run is reproducible.
Var dropout(const Var& x, double p, bool training);

}  // namespace histpol::nn
