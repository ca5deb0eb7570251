// make_policy: the six policies by name.
#include "libcore/base/error.hpp"
#include "libcore/policy/act_policy.hpp"
#include "libcore/policy/diffusion_policy.hpp"

namespace histpol::policy {

nn::TransformerLayerOptions transformer_layer_options(const PolicyConfig& c) {
  nn::TransformerLayerOptions o;
  o.d_model = c.d_model;
  o.nhead = c.heads;
  o.dim_feedforward = c.ffn;
  o.dropout = c.dropout;
  return o;
}

std::unique_ptr<Policy> make_policy(const PolicyConfig& c) {
  c.validate();
  if (c.policy == "hist-act" || c.policy == "act") return std::make_unique<ActPolicy>(c);
  return std::make_unique<DiffusionPolicy>(c);  // hist-dp, dp, hist-rise, rise
}

}  // namespace histpol::policy
