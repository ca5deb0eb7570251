// HistDP / DP and HistRISE / RISE: the factory builds all six policies; predictions are
// reproducible for a seed; and the point of the paper in miniature: two samples whose current
// observations are identical but whose histories differ need different action chunks: HistRISE
// and HistDP sample the right chunk for each, DP samples either mode at random.
#include <gtest/gtest.h>

#include "libcore/nn/flat_parameters.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/optim/optim.hpp"
#include "libcore/policy/diffusion_policy.hpp"
#include "tests/libcore/policy/policy_fixtures.hpp"

namespace histpol::policy {
namespace {

PolicyConfig small_config(const std::string& name) { return test::small_config(name, 8); }

// Only the gripper channel differs, so the noisy chunk hides its mode until late in denoising:
// the denoiser must read the condition (a chunk that differed everywhere would reveal it).
dataset::Sample ambiguous_sample(const PolicyConfig& c, float sign, int history) {
  dataset::Sample s = test::ambiguous_observation(c, sign, history);
  s.actions.assign(static_cast<size_t>(c.horizon) * 10, 0.f);
  for (int h = 0; h < c.horizon; ++h) s.actions[static_cast<size_t>(h) * 10 + 9] = 0.5f * sign;
  return s;
}

struct ChunkScore {
  double error = 0;        // mean |predicted - target| of the gripper channel
  double sign_hits = 0;    // fraction of chunks whose mean gripper value has the target's sign
  double other_error = 0;  // the largest |predicted| of the channels whose target is 0
};

// Trains on both histories (lr 1e-3, batch 16), then scores the chunks predict() samples for
// both test samples over 8 seeds.
ChunkScore train_and_score(const std::string& name, int steps) {
  nn::manual_seed(1);
  ag::manual_seed(1);
  const PolicyConfig c = small_config(name);
  auto policy = make_policy(c);
  nn::FlatParameters flat(*policy);
  optim::AdamW adam(flat, {.lr = 1e-3, .weight_decay = 0});
  std::vector<dataset::Sample> samples;
  for (int i = 0; i < 16; ++i) samples.push_back(ambiguous_sample(c, i % 2 ? 1.f : -1.f, i % 2 ? 30 : 23));
  Batch batch = collate(samples, c, true);
  for (int step = 0; step < steps; ++step) {
    batch.seed = 1000 + static_cast<uint64_t>(step);
    flat.zero_grad();
    policy->loss(batch).backward();
    adam.step();
  }
  policy->eval();
  const Batch test = collate({ambiguous_sample(c, -1, 23), ambiguous_sample(c, +1, 30)}, c, false);
  ChunkScore score;
  const int seeds = 8;
  for (uint64_t seed = 0; seed < seeds; ++seed) {
    const ag::Tensor a = policy->predict(test, seed);
    const int64_t half = a.numel() / 2;
    for (int s = 0; s < 2; ++s) {
      const double target = s == 0 ? -0.5 : 0.5;
      double mean = 0;
      for (int64_t i = s * half; i < (s + 1) * half; ++i) {
        if (i % 10 == 9) mean += a.at(i) / c.horizon, score.error += std::abs(a.at(i) - target);
        else score.other_error = std::max(score.other_error, std::abs(a.at(i)));
      }
      score.sign_hits += (mean > 0) == (target > 0);
    }
  }
  score.error /= static_cast<double>(seeds) * 2 * c.horizon;
  score.sign_hits /= seeds * 2;
  return score;
}

// The diffusion loss only rewards reading the condition at high noise, where the noisy chunk
// hides its mode, so the conditioning is learned late: ~1200 steps here (ACT's test needs 150).
// HistRISE is the cheaper of the two history-aware diffusion policies, so it runs by default.
TEST(DiffusionPolicy, HistRiseLearnsTheHistoryTaskOnClouds) {
  const ChunkScore s = train_and_score("hist-rise", 1200);
  EXPECT_EQ(s.sign_hits, 1.0) << "every sampled chunk follows its history";
  EXPECT_LT(s.error, 0.15);
}

TEST(DiffusionPolicy, PredictIsReproducibleForASeed) {
  for (const char* name : {"hist-dp", "hist-rise"}) {
    nn::manual_seed(2);
    const PolicyConfig c = small_config(name);
    auto policy = make_policy(c);
    policy->eval();
    const Batch batch = collate({ambiguous_sample(c, 1, 9), ambiguous_sample(c, -1, 13)}, c, false);
    const ag::Tensor a = policy->predict(batch, 5), b = policy->predict(batch, 5), other = policy->predict(batch, 6);
    EXPECT_EQ(a.shape(), (ag::Shape{2, 8, 10})) << name;
    EXPECT_EQ(a.to_vector(), b.to_vector()) << name;
    EXPECT_NE(a.to_vector(), other.to_vector()) << name;
    for (double v : a.to_vector()) EXPECT_LE(std::abs(v), 1.0) << "clip_sample keeps actions in [-1, 1]";
    // The loss is a function of the batch, including its seed.
    Batch train = collate({ambiguous_sample(c, 1, 9), ambiguous_sample(c, -1, 13)}, c, true);
    train.seed = 3;
    const double l1 = policy->loss(train).item(), l2 = policy->loss(train).item();
    train.seed = 4;
    EXPECT_EQ(l1, l2) << name;
    EXPECT_NE(l1, policy->loss(train).item()) << name;
  }
}

TEST(DiffusionPolicy, FactoryBuildsAllSixWithPyTorchNames) {
  for (const char* name : {"hist-act", "act", "hist-dp", "dp", "hist-rise", "rise"}) {
    nn::manual_seed(3);
    auto policy = make_policy(small_config(name));
    EXPECT_EQ(policy->config().policy, name);
    std::vector<std::string> names;
    for (const auto& [n, v] : policy->named_parameters()) names.push_back(n);
    auto has = [&](const std::string& n) { return std::find(names.begin(), names.end(), n) != names.end(); };
    const std::string s = name;
    EXPECT_EQ(has("obs.track_encoder.pool.query"), s.rfind("hist-", 0) == 0) << s;
    if (s.find("act") != std::string::npos) continue;
    EXPECT_TRUE(has("readout")) << s;
    EXPECT_TRUE(has("encoder.layers.0.self_attn.in_proj_weight")) << s;
    EXPECT_TRUE(has("head.model.down_modules.0.0.blocks.0.block.0.weight")) << s;
    EXPECT_EQ(has("obs.cloud_encoder.point_mlp.0.weight"), s.find("rise") != std::string::npos) << s;
    EXPECT_EQ(has("obs.image_encoder.stem.weight"), s.find("rise") == std::string::npos) << s;
  }
  PolicyConfig odd = small_config("dp");
  odd.diffusion_hidden = 40;  // widths 20 and 40: not whole GroupNorm groups
  try {
    make_policy(odd);
    ADD_FAILURE() << "diffusion_hidden 40 was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("diffusion_hidden"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace histpol::policy

namespace histpol::policy {
namespace {

// HistDP against DP, as ActPolicy.HistoryDisambiguatesIdenticalObservations. HistDP's
// conditioning is learned between 1500 and 3000 steps (HistRISE's by 1200), so this takes about
// two minutes of CPU (the suite's longest test).
TEST(DiffusionPolicy, HistoryDisambiguatesIdenticalObservations) {
  const ChunkScore hist = train_and_score("hist-dp", 3000), markov = train_and_score("dp", 3000);
  EXPECT_EQ(hist.sign_hits, 1.0) << "HistDP samples the chunk its history calls for";
  EXPECT_LT(hist.error, 0.1);
  EXPECT_LE(markov.sign_hits, 0.75) << "DP sees one observation with two targets and picks a mode at random";
  EXPECT_GT(markov.error, 0.25);
  std::printf("HistDP: gripper error %.3f, right side %.0f%%; DP: %.3f, %.0f%%\n", hist.error, 100 * hist.sign_hits, markov.error,
              100 * markov.sign_hits);
}

}  // namespace
}  // namespace histpol::policy
