// The track encoder: patching, padding invariance and float64 gradients.
#include <gtest/gtest.h>

#include <random>

#include "libcore/autograd/gradcheck.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/policy/batch.hpp"
#include "libcore/policy/track_encoder.hpp"

namespace histpol::policy {
namespace {

using ag::DType;
using ag::Tensor;

std::vector<float> random_track(int64_t frames, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> d(-1, 1);
  std::vector<float> v(static_cast<size_t>(frames) * 3);
  for (float& x : v) x = d(rng);
  return v;
}

TEST(Patchify, LastPatchRepeatsTheLastFrame) {
  const std::vector<float> track = random_track(6, 1);  // 6 frames, P = 4 -> 2 patches
  EXPECT_EQ(num_patches(6, 4), 2);
  EXPECT_EQ(num_patches(8, 4), 2);
  EXPECT_EQ(num_patches(9, 4), 3);
  std::vector<float> out(2 * 12);
  patchify_track(track.data(), 6, 4, out.data());
  for (int f = 0; f < 8; ++f)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(out[f * 3 + k], track[std::min(f, 5) * 3 + k]) << "frame " << f;
}

// One track alone and the same track padded inside a batch with a longer one give the same token.
TEST(TrackEncoder, OutputDoesNotDependOnPadding) {
  nn::manual_seed(7);
  TrackEncoderConfig c;
  c.dim = 16;
  c.heads = 2;
  c.ffn = 32;
  TrackEncoder enc(c);
  enc.eval();
  const auto short_track = random_track(10, 2), long_track = random_track(37, 3);
  auto run = [&](const std::vector<const std::vector<float>*>& tracks) {
    int64_t n_max = 0;
    for (auto* t : tracks) n_max = std::max(n_max, num_patches(static_cast<int64_t>(t->size() / 3), c.patch));
    Tensor patches = Tensor::zeros({static_cast<int64_t>(tracks.size()), n_max, 3 * c.patch});
    Tensor mask = Tensor::full({static_cast<int64_t>(tracks.size()), n_max}, 1.0, DType::kU8);
    for (size_t i = 0; i < tracks.size(); ++i) {
      const int64_t frames = static_cast<int64_t>(tracks[i]->size() / 3);
      patchify_track(tracks[i]->data(), frames, c.patch, patches.data<float>() + i * n_max * 3 * c.patch);
      for (int64_t p = 0; p < num_patches(frames, c.patch); ++p) mask.data<uint8_t>()[i * n_max + p] = 0;
    }
    ag::NoGradGuard g;
    return enc.forward(ag::Var(patches), mask).data().to_vector();
  };
  const auto alone = run({&short_track});
  const auto padded = run({&long_track, &short_track});
  ASSERT_EQ(alone.size(), 16u);
  ASSERT_EQ(padded.size(), 32u);
  for (int i = 0; i < 16; ++i) EXPECT_NEAR(padded[16 + i], alone[i], 1e-5) << "channel " << i;
  // And the token does depend on the track (the test could fail).
  const auto other = run({&long_track});
  double diff = 0;
  for (int i = 0; i < 16; ++i) diff += std::abs(other[i] - alone[i]);
  EXPECT_GT(diff, 1e-3);
}

TEST(TrackEncoder, JacobianMatchesFiniteDifferences) {
  nn::manual_seed(11);
  nn::DefaultDTypeGuard f64(DType::kF64);
  TrackEncoderConfig c;
  c.patch = 2;
  c.dim = 4;
  c.heads = 2;
  c.ffn = 6;
  TrackEncoder enc(c);
  enc.eval();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> d(-1, 1);
  std::vector<double> v(2 * 3 * 6);
  for (double& x : v) x = d(rng);
  ag::Var patches(Tensor::from_values({2, 3, 6}, v, DType::kF64), true);
  const Tensor mask = Tensor::from_values({2, 3}, {0, 0, 1, 0, 0, 0}, DType::kU8);
  std::vector<ag::Var> leaves = {patches};
  for (ag::Var* p : enc.parameters()) leaves.push_back(*p);
  const auto r = ag::check_jacobian(leaves, [&] { return TrackEncoder::object_tokens(enc.forward(patches, mask), 1, 1, 2); });
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_GT(r.checked, 100);
}

TEST(TrackEncoder, ParameterNamesArePyTorchStyle) {
  TrackEncoder enc(TrackEncoderConfig{});
  std::vector<std::string> names;
  for (const auto& [name, var] : enc.named_parameters()) names.push_back(name);
  for (const char* expected : {"patch_mlp.0.weight", "patch_mlp.2.bias", "pool.query", "pool.attn.in_proj_weight",
                               "pool.attn.out_proj.weight", "norm_ffn.weight", "ffn.0.weight", "norm.bias"})
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
}

}  // namespace
}  // namespace histpol::policy
