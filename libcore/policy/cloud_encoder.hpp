// The point-cloud encoder of HistRISE / RISE: points are grouped into coarse voxel cells, a
// shared point MLP is max-pooled per cell, and each cell token gets a 3D sinusoidal encoding of
// its centre (RISE: sparse convolutions + sinusoidal positions; reference 1.4). At most
// max_cloud_tokens cells per cloud, padded and masked.
#pragma once

#include <utility>
#include <vector>

#include "libcore/nn/layers.hpp"
#include "libcore/policy/policy_config.hpp"

namespace histpol::policy {

using ag::Var;

class CloudEncoder : public nn::Module {
 public:
  explicit CloudEncoder(const PolicyConfig& config);
  // cloud [P_total, 6] (xyz base metres, rgb), offsets B + 1 -> tokens [B, M, d_model] and
  // padding [B, M] u8 (1 = padding).
  std::pair<Var, ag::Tensor> forward(const ag::Tensor& cloud, const std::vector<int64_t>& offsets) const;

 private:
  PolicyConfig config_;
};

}  // namespace histpol::policy
