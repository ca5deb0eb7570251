// The point-cloud encoder: voxel quantisation, cell grouping, a max-pooled point MLP per cell.
#include "libcore/policy/cloud_encoder.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "libcore/base/error.hpp"
#include "libcore/nn/positional.hpp"

namespace histpol::policy {

namespace {

using Key = std::array<int64_t, 3>;

// ImageNet statistics, as RISE normalises point colours (reference 1.3).
constexpr double kMean[3] = {0.485, 0.456, 0.406};
constexpr double kStd[3] = {0.229, 0.224, 0.225};
constexpr int kFeatures = 6;

int64_t floor_div(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

struct Cell {
  Key key;
  std::vector<std::array<double, kFeatures>> voxels;  // features of its quantised points
};

// Steps 1-3 of the header for one cloud of `n` points (rows of 6 doubles).
std::vector<Cell> group_cloud(const std::vector<double>& pts, int64_t n, double voxel_m, int max_cells) {
  // 1. Quantise: sort by voxel key, average runs of equal keys.
  std::vector<std::pair<Key, int64_t>> keyed(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    Key k;
    for (int a = 0; a < 3; ++a) k[a] = static_cast<int64_t>(std::floor(pts[i * 6 + a] / voxel_m));
    keyed[static_cast<size_t>(i)] = {k, i};
  }
  std::sort(keyed.begin(), keyed.end());
  struct Voxel {
    Key cell;
    std::array<double, 6> mean;
  };
  std::vector<Voxel> voxels;
  for (size_t i = 0; i < keyed.size();) {
    size_t j = i;
    std::array<double, 6> sum{};
    for (; j < keyed.size() && keyed[j].first == keyed[i].first; ++j)
      for (int a = 0; a < 6; ++a) sum[a] += pts[keyed[j].second * 6 + a];
    Voxel v;
    for (int a = 0; a < 3; ++a) v.cell[a] = floor_div(keyed[i].first[a], CloudEncoder::kCellVoxels);
    for (int a = 0; a < 6; ++a) v.mean[a] = sum[a] / static_cast<double>(j - i);
    voxels.push_back(v);
    i = j;
  }
  // 2. Group voxels by cell (the voxel order above is lexicographic, so sort stably by cell).
  std::stable_sort(voxels.begin(), voxels.end(), [](const Voxel& a, const Voxel& b) { return a.cell < b.cell; });
  const double cell_m = voxel_m * CloudEncoder::kCellVoxels;
  std::vector<Cell> cells;
  for (const Voxel& v : voxels) {
    if (cells.empty() || cells.back().key != v.cell) cells.push_back({v.cell, {}});
    std::array<double, kFeatures> f;
    for (int a = 0; a < 3; ++a) f[a] = (v.mean[a] - (static_cast<double>(v.cell[a]) + 0.5) * cell_m) / (cell_m / 2);
    for (int a = 0; a < 3; ++a) f[3 + a] = (v.mean[3 + a] - kMean[a]) / kStd[a];
    cells.back().voxels.push_back(f);
  }
  // 3. The most populated cells first; ties keep the cell order.
  std::stable_sort(cells.begin(), cells.end(), [](const Cell& a, const Cell& b) { return a.voxels.size() > b.voxels.size(); });
  if (static_cast<int>(cells.size()) > max_cells) cells.resize(static_cast<size_t>(max_cells));
  return cells;
}

}  // namespace

CloudEncoder::CloudEncoder(const PolicyConfig& c)
    : point_mlp({kFeatures, 64, c.d_model}, nn::Activation::kRelu), proj(c.d_model, c.d_model), config_(c) {
  register_module("point_mlp", point_mlp);
  register_module("proj", proj);
}

std::pair<Var, ag::Tensor> CloudEncoder::forward(const ag::Tensor& cloud, const std::vector<int64_t>& offsets) const {
  if (offsets.size() < 2 || !cloud.defined() || cloud.ndim() != 2 || cloud.size(1) != 6 || offsets.back() > cloud.size(0))
    throw Error("CloudEncoder: cloud " + (cloud.defined() ? ag::shape_str(cloud.shape()) : std::string("(none)")) +
                " and offsets do not fit [P_total, 6] with B + 1 offsets");
  const int64_t B = static_cast<int64_t>(offsets.size()) - 1, d = config_.d_model;
  const ag::DType dtype = cloud.dtype();
  const std::vector<double> all = cloud.to_vector();
  std::vector<std::vector<Cell>> grouped(static_cast<size_t>(B));
  int64_t M = 1, Q = 0;
  for (int64_t b = 0; b < B; ++b) {
    const int64_t n = offsets[b + 1] - offsets[b];
    std::vector<double> pts(all.begin() + offsets[b] * 6, all.begin() + offsets[b + 1] * 6);
    grouped[b] = group_cloud(pts, n, config_.cloud_voxel_m, config_.max_cloud_tokens);
    M = std::max<int64_t>(M, static_cast<int64_t>(grouped[b].size()));
    for (const Cell& cell : grouped[b]) Q += static_cast<int64_t>(cell.voxels.size());
  }
  // Voxel features [Q, 6], in slot order: slot b * M + m owns rows [cell_rows[slot], cell_rows[slot + 1]),
  // none for a padding slot.
  std::vector<double> features;
  features.reserve(static_cast<size_t>(std::max<int64_t>(Q, 1) * kFeatures));
  std::vector<int64_t> cell_rows(static_cast<size_t>(B * M + 1), 0);
  ag::Tensor padding = ag::Tensor::full({B, M}, 1.0, ag::DType::kU8);
  std::vector<double> centres(static_cast<size_t>(B * M * 3), 0.0);
  const double cell_m = config_.cloud_voxel_m * kCellVoxels;
  for (int64_t b = 0; b < B; ++b)
    for (int64_t m = 0; m < M; ++m) {
      const int64_t slot = b * M + m;
      cell_rows[static_cast<size_t>(slot) + 1] = cell_rows[static_cast<size_t>(slot)];
      if (m >= static_cast<int64_t>(grouped[b].size())) continue;
      const Cell& cell = grouped[b][static_cast<size_t>(m)];
      padding.data<uint8_t>()[slot] = 0;
      for (int a = 0; a < 3; ++a) centres[slot * 3 + a] = (static_cast<double>(cell.key[a]) + 0.5) * cell_m;
      for (const auto& voxel : cell.voxels) features.insert(features.end(), voxel.begin(), voxel.end());
      cell_rows[static_cast<size_t>(slot) + 1] += static_cast<int64_t>(cell.voxels.size());
    }
  if (Q == 0) features.assign(kFeatures, 0.0);  // every cloud empty: one dummy row, all padding
  const Var h = point_mlp.forward(Var(ag::Tensor::from_values({std::max<int64_t>(Q, 1), kFeatures}, features, dtype)));
  // [B*M, d]: the max over each cell's voxels; padding cells (empty segments) are zeros.
  Var cells = ag::segment_max(h, cell_rows, 0.0);
  const ag::Tensor cell_pad = padding.reshape({B * M, 1});
  // The cell centre's sinusoidal encoding, in voxel units (RISE encodes voxel coordinates); the
  // padding cells' rows are zeroed with the tokens below.
  const ag::Tensor pos = nn::sinusoidal_encoding_3d_padded(centres, d, 1.0 / config_.cloud_voxel_m, dtype);
  Var tokens = proj.forward(cells) + Var(pos);
  tokens = ag::masked_fill(tokens, cell_pad, 0.0);
  return {ag::reshape(tokens, {B, M, d}), padding};
}

}  // namespace histpol::policy
