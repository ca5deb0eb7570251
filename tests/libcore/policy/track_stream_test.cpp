// The streaming track encoder equals the full encoder as the history grows frame by frame,
// through partial patches, and starts over when the history is not an extension.
#include <gtest/gtest.h>

#include <random>

#include "libcore/nn/init.hpp"
#include "libcore/policy/batch.hpp"
#include "libcore/policy/track_stream.hpp"

namespace histpol::policy {
namespace {

std::vector<double> full_tokens(const TrackEncoder& enc, const std::vector<float>& xyz, int64_t tracks, int64_t frames,
                               int64_t stride, int patch) {
  const int64_t n = num_patches(frames, patch);
  ag::Tensor patches = ag::Tensor::zeros({tracks, n, 3 * patch});
  for (int64_t t = 0; t < tracks; ++t) patchify_track(xyz.data() + t * stride * 3, frames, patch, patches.data<float>() + t * n * 3 * patch);
  ag::NoGradGuard g;
  return enc.forward(ag::Var(patches), ag::Tensor::zeros({tracks, n}, ag::DType::kU8)).data().to_vector();
}

TrackEncoderConfig small_config() {
  TrackEncoderConfig c;
  c.dim = 32;
  c.heads = 4;
  c.ffn = 48;
  return c;
}

// `tracks` random walks of `total` frames, [tracks, total, 3].
std::vector<float> random_walks(int64_t tracks, int64_t total, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> step(0, 0.05f);
  std::vector<float> all(static_cast<size_t>(tracks * total * 3));
  for (int64_t t = 0; t < tracks; ++t)
    for (int64_t f = 1; f < total; ++f)
      for (int k = 0; k < 3; ++k) all[(t * total + f) * 3 + k] = all[(t * total + f - 1) * 3 + k] + step(rng);
  return all;
}

TEST(TrackEncoderStream, MatchesTheFullEncoderAsHistoryGrows) {
  nn::manual_seed(4);
  const TrackEncoderConfig c = small_config();
  TrackEncoder enc(c);
  enc.eval();
  const int64_t tracks = 3, total = 75;
  const std::vector<float> all = random_walks(tracks, total, 9);
  TrackEncoderStream stream(enc);
  std::vector<float> prefix;
  for (int64_t frames : {1, 2, 3, 4, 5, 9, 12, 13, 40, 41, 75}) {
    // The runtime hands over the history [tracks, frames, 3] each query.
    prefix.clear();
    for (int64_t t = 0; t < tracks; ++t) prefix.insert(prefix.end(), all.begin() + t * total * 3, all.begin() + (t * total + frames) * 3);
    const auto got = stream.encode(prefix.data(), tracks, frames).to_vector();
    const auto expected = full_tokens(enc, all, tracks, frames, total, c.patch);
    ASSERT_EQ(got.size(), expected.size());
    for (size_t i = 0; i < got.size(); ++i) ASSERT_NEAR(got[i], expected[i], 2e-4) << "frames " << frames << " element " << i;
    EXPECT_EQ(stream.committed_patches(), frames / c.patch);
  }
  // A shorter, different history (a new trial) restarts the stream.
  std::vector<float> other(static_cast<size_t>(tracks * 6 * 3), 0.2f);
  const auto restarted = stream.encode(other.data(), tracks, 6).to_vector();
  const auto expected = full_tokens(enc, other, tracks, 6, 6, c.patch);
  for (size_t i = 0; i < restarted.size(); ++i) EXPECT_NEAR(restarted[i], expected[i], 2e-4);
  EXPECT_EQ(stream.committed_patches(), 1);
}

TEST(TrackEncoderStream, HeldFramesAreNeverCommitted) {
  // "hold": at query q the newest `lag` frames repeat the last tracked one; by the next query
  // they are tracked. The stream commits only tracked frames, so it never starts over, and each
  // query equals the full encoder on that query's held history.
  nn::manual_seed(5);
  const TrackEncoderConfig c = small_config();
  TrackEncoder enc(c);
  enc.eval();
  const int64_t tracks = 2, total = 60, lag = 7;
  const std::vector<float> all = random_walks(tracks, total, 3);
  TrackEncoderStream stream(enc);
  std::vector<float> held;
  int64_t committed = 0;
  for (int64_t frames = 10; frames <= total; frames += 5) {
    const int64_t tracked = frames - lag;
    held.clear();
    for (int64_t t = 0; t < tracks; ++t)
      for (int64_t f = 0; f < frames; ++f) {
        const int64_t src = (t * total + std::min(f, tracked - 1)) * 3;
        held.insert(held.end(), all.begin() + src, all.begin() + src + 3);
      }
    const auto got = stream.encode(held.data(), tracks, frames, tracked).to_vector();
    const auto expected = full_tokens(enc, held, tracks, frames, frames, c.patch);
    for (size_t i = 0; i < got.size(); ++i) ASSERT_NEAR(got[i], expected[i], 2e-4) << "frames " << frames << " element " << i;
    EXPECT_EQ(stream.committed_patches(), tracked / c.patch) << "only tracked frames are final";
    EXPECT_GE(stream.committed_patches(), committed) << "the stream never started over";
    committed = stream.committed_patches();
  }
}

}  // namespace
}  // namespace histpol::policy
