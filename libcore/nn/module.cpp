// Registration and traversal of the module tree.
#include "libcore/nn/module.hpp"

namespace histpol::nn {

Var& Module::register_parameter(const std::string& name, Var& slot, Tensor init) {
  slot = Var(std::move(init), true);
  params_.emplace_back(name, &slot);
  return slot;
}

void Module::register_module(const std::string& name, Module& child) {
  children_.emplace_back(name, &child);
}

void Module::collect(const std::string& prefix, std::vector<std::pair<std::string, Var*>>& out) {
  for (auto& [name, var] : params_) out.emplace_back(prefix + name, var);
  for (auto& [name, child] : children_) child->collect(prefix + name + ".", out);
}

std::vector<std::pair<std::string, Var*>> Module::named_parameters() {
  std::vector<std::pair<std::string, Var*>> out;
  collect("", out);
  return out;
}

std::vector<Var*> Module::parameters() {
  std::vector<Var*> out;
  for (auto& [name, var] : named_parameters()) out.push_back(var);
  return out;
}

int64_t Module::num_parameters() {
  int64_t n = 0;
  for (Var* v : parameters()) n += v->numel();
  return n;
}

void Module::train(bool on) {
  training_ = on;
  for (auto& [name, child] : children_) child->train(on);
}

}  // namespace histpol::nn
