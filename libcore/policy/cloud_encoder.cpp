// Placeholder until the point-cloud encoder lands (hist-rise / rise are refused meanwhile).
#include "libcore/policy/cloud_encoder.hpp"

#include "libcore/base/error.hpp"

namespace histpol::policy {

CloudEncoder::CloudEncoder(const PolicyConfig& config) : config_(config) {
  throw Error("the point-cloud policies (hist-rise, rise) are not available in this build");
}

std::pair<Var, ag::Tensor> CloudEncoder::forward(const ag::Tensor&, const std::vector<int64_t>&) const { return {}; }

}  // namespace histpol::policy
