// Module: the base of every layer. Parameters and submodules are registered under names, so
// named_parameters() yields PyTorch state_dict keys ("encoder.layers.0.self_attn.in_proj_weight")
// and a PyTorch user can load our weights without a name map.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "libcore/autograd/ops.hpp"

namespace histpol::nn {

using ag::DType;
using ag::Shape;
using ag::Tensor;
using ag::Var;

class Module {
 public:
  Module() = default;
  virtual ~Module() = default;
  // Registered members are referenced by address, so modules never move or copy.
  Module(const Module&) = delete;
  Module& operator=(const Module&) = delete;

  // Every parameter below this module, depth-first in registration order, with dotted names.
  std::vector<std::pair<std::string, Var*>> named_parameters();
  std::vector<Var*> parameters();
  int64_t num_parameters();

  void train(bool on = true);
  void eval() { train(false); }
  bool is_training() const { return training_; }

 protected:
  // Creates the parameter `name` in `slot` (a member of the derived module) from `init`.
  Var& register_parameter(const std::string& name, Var& slot, Tensor init);
  // Registers a member submodule; its parameters appear as "name.<param>".
  void register_module(const std::string& name, Module& child);

 private:
  void collect(const std::string& prefix, std::vector<std::pair<std::string, Var*>>& out);

  std::vector<std::pair<std::string, Var*>> params_;
  std::vector<std::pair<std::string, Module*>> children_;
  bool training_ = true;
};

}  // namespace histpol::nn
