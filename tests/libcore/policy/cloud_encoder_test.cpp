// The point-cloud encoder: cell grouping and the token budget, padding invariance across a
// batch, a float64 Jacobian check over every parameter, and the cells' place in the token
// sequence's padding mask.
#include <gtest/gtest.h>

#include <random>

#include "libcore/autograd/gradcheck.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/policy/cloud_encoder.hpp"
#include "libcore/policy/observation_tokens.hpp"

namespace histpol::policy {
namespace {

PolicyConfig cloud_config() {
  PolicyConfig c;
  c.policy = "rise";
  c.obs = "cloud";
  c.d_model = 12;
  c.heads = 2;
  c.cloud_voxel_m = 0.02;  // cells of 8 cm
  c.max_cloud_tokens = 8;
  return c;
}

// `n` points spread over the cells whose lower corners are listed (8 cm cells), coloured at random.
std::vector<double> points_in_cells(const std::vector<std::array<double, 3>>& corners, int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> in(0.001, 0.079), colour(0, 1);
  std::vector<double> pts;
  for (int i = 0; i < n; ++i) {
    const auto& c = corners[static_cast<size_t>(i) % corners.size()];
    pts.insert(pts.end(), {c[0] + in(rng), c[1] + in(rng), c[2] + in(rng), colour(rng), colour(rng), colour(rng)});
  }
  return pts;
}

// Concatenates clouds into the batch layout: [P_total, 6] and B + 1 offsets.
std::pair<ag::Tensor, std::vector<int64_t>> batch_of(const std::vector<std::vector<double>>& clouds, ag::DType dtype = ag::DType::kF32) {
  std::vector<double> all;
  std::vector<int64_t> offsets{0};
  for (const auto& c : clouds) all.insert(all.end(), c.begin(), c.end()), offsets.push_back(offsets.back() + static_cast<int64_t>(c.size() / 6));
  return {ag::Tensor::from_values({static_cast<int64_t>(all.size() / 6), 6}, all, dtype), offsets};
}

TEST(CloudEncoder, KeepsTheMostPopulatedCellsUpToTheBudget) {
  nn::manual_seed(1);
  PolicyConfig c = cloud_config();
  c.max_cloud_tokens = 2;
  CloudEncoder enc(c);
  // Cell A gets 60 points, B 30, C 3 (two cells apart so none share a voxel).
  std::vector<double> cloud = points_in_cells({{0.16, 0.0, 0.0}}, 60, 1);
  for (double v : points_in_cells({{0.32, 0.16, 0.0}}, 30, 2)) cloud.push_back(v);
  for (double v : points_in_cells({{0.0, 0.32, 0.08}}, 3, 3)) cloud.push_back(v);
  auto [t, offsets] = batch_of({cloud});
  const auto [tokens, padding] = enc.forward(t, offsets);
  EXPECT_EQ(tokens.shape(), (ag::Shape{1, 2, 12}));
  EXPECT_EQ(padding.to_vector(), (std::vector<double>{0, 0}));
  // The first token is the most populated cell: its position channels encode A's centre.
  const auto [single, pad1] = enc.forward(batch_of({points_in_cells({{0.16, 0.0, 0.0}}, 60, 1)}).first, {0, 60});
  for (int64_t j = 0; j < 12; ++j) EXPECT_FLOAT_EQ(tokens.data().at(j), single.data().at(j));
  // An empty cloud gives one padding token of zeros.
  const auto [empty, pad_empty] = enc.forward(ag::Tensor::zeros({1, 6}), {0, 0});
  EXPECT_EQ(empty.shape(), (ag::Shape{1, 1, 12}));
  EXPECT_EQ(pad_empty.to_vector(), (std::vector<double>{1}));
}

TEST(CloudEncoder, ACloudsTokensDoNotDependOnTheBatch) {
  nn::manual_seed(2);
  CloudEncoder enc(cloud_config());
  const std::vector<double> small = points_in_cells({{0.0, 0.0, 0.0}, {0.08, 0.0, 0.0}}, 40, 4);
  const std::vector<double> big = points_in_cells({{0.0, 0.0, 0.0}, {0.16, 0.08, 0.0}, {0.24, 0.0, 0.08}, {0.4, 0.4, 0.0}, {0.48, 0.0, 0.0}}, 300, 5);
  auto [alone_t, alone_o] = batch_of({small});
  auto [mixed_t, mixed_o] = batch_of({big, small});
  const auto [alone, alone_pad] = enc.forward(alone_t, alone_o);
  const auto [mixed, mixed_pad] = enc.forward(mixed_t, mixed_o);
  ASSERT_EQ(alone.shape(), (ag::Shape{1, 2, 12}));
  ASSERT_EQ(mixed.shape(), (ag::Shape{2, 5, 12}));
  for (int64_t m = 0; m < 5; ++m) EXPECT_EQ(mixed_pad.data<uint8_t>()[5 + m], m < 2 ? 0 : 1) << m;
  for (int64_t i = 0; i < 2 * 12; ++i) EXPECT_NEAR(mixed.data().at(5 * 12 + i), alone.data().at(i), 1e-6) << i;
  for (int64_t i = 2 * 12; i < 5 * 12; ++i) EXPECT_EQ(mixed.data().at(5 * 12 + i), 0.0) << "padding tokens are zero";
}

TEST(CloudEncoder, JacobianOverEveryParameter) {
  nn::manual_seed(3);
  nn::DefaultDTypeGuard f64(ag::DType::kF64);
  CloudEncoder enc(cloud_config());
  auto [cloud, offsets] = batch_of({points_in_cells({{0.0, 0.0, 0.0}, {0.08, 0.08, 0.0}}, 12, 6), points_in_cells({{0.16, 0.0, 0.0}}, 5, 7)},
                                   ag::DType::kF64);
  std::vector<ag::Var> leaves;
  for (Var* p : enc.parameters()) leaves.push_back(*p);
  const auto r = ag::check_jacobian(leaves, [&] { return enc.forward(cloud, offsets).first; });
  EXPECT_TRUE(r.ok) << r.report << " (max error " << r.max_abs_error << ")";
  EXPECT_GT(r.checked, 1000);
}

// The mask marks the padded cells only: the columns before (proprioception) and after (the
// object tokens) never pad.
TEST(WidenPadding, PlacesTheMaskBetweenNeverPaddedColumns) {
  ag::Tensor mask = ag::Tensor::zeros({2, 3}, ag::DType::kU8);
  mask.data<uint8_t>()[2] = 1;  // sample 0: its third cell pads
  mask.data<uint8_t>()[4] = 1;  // sample 1: its second and third
  mask.data<uint8_t>()[5] = 1;
  const ag::Tensor wide = widen_padding(mask, 1, 2);
  ASSERT_EQ(wide.shape(), (ag::Shape{2, 6}));
  EXPECT_EQ(wide.to_vector(), (std::vector<double>{0, 0, 0, 1, 0, 0, 0, 0, 1, 1, 0, 0}));
  EXPECT_FALSE(widen_padding(ag::Tensor(), 1, 0).defined());
}

}  // namespace
}  // namespace histpol::policy
