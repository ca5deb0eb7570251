// Optimisers over flat parameter buffers (nn::FlatParameters): AdamW with decoupled weight
// decay, SGD with momentum, a cosine learning-rate schedule with linear warm-up, gradient
// clipping by global norm, and an exponential moving average of the weights. Each update is one
// parallel loop over flat memory and allocates nothing after construction.
#pragma once

#include <functional>
#include <string>

#include "libcore/nn/flat_parameters.hpp"

namespace histpol::optim {

using ag::Tensor;

struct AdamWOptions {
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 1e-2;  // torch.optim.AdamW's default
};

// torch.optim.AdamW: p -= lr * wd * p, then the bias-corrected Adam step.
class AdamW {
 public:
  AdamW(nn::FlatParameters& params, AdamWOptions options = {});
  // Parameters for which `decays(name)` is false get no weight decay (e.g. biases, norms).
  void set_weight_decay_filter(const std::function<bool(const std::string&)>& decays);
  void step();

  void set_lr(double lr) { options_.lr = lr; }
  double lr() const { return options_.lr; }
  int64_t steps() const { return steps_; }
  // For resuming from a checkpoint: the bias correction depends on the step count.
  void set_steps(int64_t steps) { steps_ = steps; }
  Tensor& exp_avg() { return m_; }
  Tensor& exp_avg_sq() { return v_; }

 private:
  nn::FlatParameters& params_;
  AdamWOptions options_;
  Tensor m_, v_, decay_;  // decay_: per-element 1 or 0
  int64_t steps_ = 0;
};

struct SGDOptions {
  double lr = 1e-2;
  double momentum = 0.0;
  double weight_decay = 0.0;  // L2, added to the gradient as torch.optim.SGD
  bool nesterov = false;
};

class SGD {
 public:
  SGD(nn::FlatParameters& params, SGDOptions options = {});
  void step();
  void set_lr(double lr) { options_.lr = lr; }
  double lr() const { return options_.lr; }

 private:
  nn::FlatParameters& params_;
  SGDOptions options_;
  Tensor momentum_;
  int64_t steps_ = 0;
};

// Linear warm-up from 0 to base_lr over warmup_steps, then half a cosine down to min_lr at
// total_steps (and min_lr after). `step` counts from 0.
double cosine_with_warmup(int64_t step, double base_lr, int64_t warmup_steps, int64_t total_steps,
                          double min_lr = 0.0);

// The 2-norm of all gradients; if above max_norm, scales them by max_norm / (norm + 1e-6)
// (torch.nn.utils.clip_grad_norm_). Returns the norm before clipping.
double clip_grad_norm(Tensor& grads, double max_norm);
// The global 2-norm of a flat buffer, summed in fixed blocks (identical for any thread count).
double global_norm(const Tensor& values);

// shadow = decay * shadow + (1 - decay) * params after each update. With warmup (diffusion
// policy's EMAModel), decay at update t is min(max_decay, 1 - (1 + t)^-power).
struct EMAOptions {
  double decay = 0.999;
  bool warmup = false;
  double power = 0.75;
};

class EMA {
 public:
  EMA(nn::FlatParameters& params, EMAOptions options = {});
  void update();
  double current_decay() const;
  int64_t updates() const { return updates_; }
  void set_updates(int64_t updates) { updates_ = updates; }  // for resuming from a checkpoint
  Tensor& shadow() { return shadow_; }
  // Writes the averaged weights into the model's parameters (e.g. before evaluation/export).
  void copy_to(nn::FlatParameters& params) const;

 private:
  nn::FlatParameters& params_;
  EMAOptions options_;
  Tensor shadow_;
  int64_t updates_ = 0;
};

}  // namespace histpol::optim
