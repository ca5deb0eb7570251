// The point-cloud encoder of HistRISE / RISE: points are grouped into coarse voxel cells, a
// shared point MLP is max-pooled per cell, and each cell token gets a 3D sinusoidal encoding of
// its centre (RISE: sparse convolutions + sinusoidal positions; reference 1.4). At most
// max_cloud_tokens cells per cloud, padded and masked.
//   1. The cloud is quantised at cloud_voxel_m: the points of one voxel average into one.
//   2. Voxels group into cells of kCellVoxels^3 voxels (8 cm at the default 2 cm; RISE's sparse
//      ResNet makes ~16 cm cells from 5 mm voxels, too coarse for tabletop objects of 4-8 cm).
//   3. The max_cloud_tokens most populated cells are kept (ties: lowest cell index first), in
//      that order.
//   4. Each voxel's features [(xyz - cell centre) / (cell size / 2), ImageNet-normalised rgb]
//      go through point_mlp (6 -> 64 -> d_model, ReLU); the max over the cell's voxels, then
//      `proj`, gives the cell token, plus the 3D sinusoidal encoding of the cell centre in voxel
//      units (the first 6 floor(d_model / 6) channels; the rest get none).
// Each cloud is grouped on its own, so a cloud's tokens do not depend on the batch around it.
#pragma once

#include <utility>
#include <vector>

#include "libcore/nn/layers.hpp"
#include "libcore/policy/policy_config.hpp"

namespace histpol::policy {

using ag::Var;

class CloudEncoder : public nn::Module {
 public:
  static constexpr int kCellVoxels = 4;  // cell edge, in voxels of cloud_voxel_m

  explicit CloudEncoder(const PolicyConfig& config);
  // cloud [P_total, 6] (xyz base metres, rgb in [0, 1]), offsets B + 1 -> tokens [B, M, d_model]
  // and padding [B, M] u8 (1 = padding); M = the most cells any cloud keeps (>= 1). An empty
  // cloud gives one padding token.
  std::pair<Var, ag::Tensor> forward(const ag::Tensor& cloud, const std::vector<int64_t>& offsets) const;

  nn::MLP point_mlp;
  nn::Linear proj;

 private:
  PolicyConfig config_;
};

}  // namespace histpol::policy
