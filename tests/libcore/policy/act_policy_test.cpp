// HistACT / ACT: shapes, names, and the point of the paper in miniature: two samples whose
// current observations are identical but whose histories differ need different actions. The
// history-aware policy learns both; the Markovian one cannot do better than their average.
#include <gtest/gtest.h>

#include "libcore/autograd/gradcheck.hpp"
#include "libcore/base/error.hpp"
#include "libcore/nn/flat_parameters.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/optim/optim.hpp"
#include "libcore/policy/act_policy.hpp"
#include "libcore/policy/observation_tokens.hpp"
#include "tests/libcore/policy/policy_fixtures.hpp"

namespace histpol::policy {
namespace {

PolicyConfig small_config(const std::string& name) { return test::small_config(name, 4); }

// The target chunk is sign * 0.5 everywhere.
dataset::Sample ambiguous_sample(const PolicyConfig& c, float sign, int history) {
  dataset::Sample s = test::ambiguous_observation(c, sign, history);
  s.actions.assign(static_cast<size_t>(c.horizon) * 10, 0.5f * sign);
  return s;
}

double train_and_loss(const std::string& name) {
  nn::manual_seed(1);
  ag::manual_seed(1);
  const PolicyConfig c = small_config(name);
  ActPolicy policy(c);
  return test::fit_batch(policy, collate({ambiguous_sample(c, -1, 23), ambiguous_sample(c, +1, 30)}, c, true));
}

TEST(ActPolicy, HistoryDisambiguatesIdenticalObservations) {
  const double hist = train_and_loss("hist-act"), markov = train_and_loss("act");
  EXPECT_LT(hist, 0.05) << "HistACT fits both histories";
  EXPECT_GT(markov, 0.4) << "ACT sees one observation with two targets (L1 optimum: 0.5)";
}

TEST(ActPolicy, PredictShapesAndDeterminism) {
  nn::manual_seed(2);
  const PolicyConfig c = small_config("hist-act");
  ActPolicy policy(c);
  policy.eval();
  const Batch batch = collate({ambiguous_sample(c, 1, 9)}, c, false);
  const ag::Tensor a = policy.predict(batch, 0), b = policy.predict(batch, 0);
  EXPECT_EQ(a.shape(), (ag::Shape{1, 4, 10}));
  EXPECT_EQ(a.to_vector(), b.to_vector());
  std::vector<std::string> names;
  for (const auto& [n, v] : policy.named_parameters()) names.push_back(n);
  for (const char* expected : {"obs.track_encoder.pool.query", "obs.image_encoder.stem.weight", "encoder.layers.0.self_attn.in_proj_weight",
                               "decoder.layers.0.multihead_attn.in_proj_weight", "query_embed", "action_head.weight", "obs.token_type.weight"})
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
  // The baseline has no track parameters at all.
  ActPolicy act(small_config("act"));
  for (const auto& [n, v] : act.named_parameters()) EXPECT_EQ(n.find("track"), std::string::npos) << n;
}

TEST(Collate, HistoryWindowKeepsTheLastFramesRelativeToTheWindowStart) {
  PolicyConfig c = small_config("hist-act");
  c.track.patch = 2;
  c.track.history_window = 4;
  dataset::Sample s = ambiguous_sample(c, 1, 10);
  for (size_t f = 0; f < 10; ++f) s.tracks[f * 3] = static_cast<float>(f);  // track 0: x = frame index
  const Batch b = collate({s}, c, false);
  ASSERT_EQ(b.track_patches.shape(), (ag::Shape{6, 2, 6}));
  const float* p = b.track_patches.data<float>();
  for (int f = 0; f < 4; ++f) EXPECT_FLOAT_EQ(p[f * 3], static_cast<float>(f)) << "frames 6..9 minus frame 6";
}

TEST(Collate, HoldFillsTheFramesNotTrackedYetWithTheLastTrackedOne) {
  PolicyConfig c = small_config("hist-act");
  c.track.patch = 4;
  dataset::Sample lagged = ambiguous_sample(c, 1, 7);
  for (size_t t = 0; t < 6; ++t)
    for (size_t f = 0; f < 7; ++f) lagged.tracks[(t * 7 + f) * 3] = static_cast<float>(10 * t + f);
  lagged.drop = 5;  // 12 frames elapsed, 7 tracked
  // The same history written out by hand: frames 7..11 repeat frame 6.
  dataset::Sample full = lagged;
  full.drop = 0;
  full.history = 12;
  full.tracks.clear();
  full.track_visible.clear();
  for (size_t t = 0; t < 6; ++t)
    for (size_t f = 0; f < 12; ++f) {
      const size_t src = (t * 7 + std::min<size_t>(f, 6)) * 3;
      full.tracks.insert(full.tracks.end(), lagged.tracks.begin() + src, lagged.tracks.begin() + src + 3);
      full.track_visible.push_back(1);
    }
  c.track.lag_fill = "hold";
  const Batch held = collate({lagged}, c, false);
  const Batch expected = collate({full}, c, false);
  EXPECT_EQ(seen_frames(lagged, c), 12);
  ASSERT_EQ(held.track_patches.shape(), (ag::Shape{6, 3, 12}));
  ASSERT_EQ(held.track_patches.shape(), expected.track_patches.shape());
  for (int64_t i = 0; i < held.track_patches.numel(); ++i)
    ASSERT_EQ(held.track_patches.data<float>()[i], expected.track_patches.data<float>()[i]) << i;
  for (int64_t i = 0; i < held.track_mask.numel(); ++i) EXPECT_EQ(held.track_mask.data<uint8_t>()[i], 0);
  // "truncate" (the paper's) ignores the missing frames: 7 frames, 2 patches.
  c.track.lag_fill = "truncate";
  EXPECT_EQ(seen_frames(lagged, c), 7);
  EXPECT_EQ(collate({lagged}, c, false).track_patches.shape(), (ag::Shape{6, 2, 12}));
}


TEST(ActPolicy, WithoutProprioceptionThePredictionIgnoresIt) {
  nn::manual_seed(3);
  PolicyConfig c = small_config("act");
  c.use_proprio = false;
  ActPolicy policy(c);
  policy.eval();
  dataset::Sample a = ambiguous_sample(c, 1, 5), b = a;
  b.proprio.assign(10, -0.7f);
  EXPECT_EQ(policy.predict(collate({a}, c, false), 0).to_vector(), policy.predict(collate({b}, c, false), 0).to_vector());
  c.use_proprio = true;
  nn::manual_seed(3);
  ActPolicy with(c);
  with.eval();
  EXPECT_NE(with.predict(collate({a}, c, false), 0).to_vector(), with.predict(collate({b}, c, false), 0).to_vector());
  EXPECT_FALSE(PolicyConfig::from_json(policy.config().to_json()).use_proprio);
}


TEST(ObjectPositionEncoding, IsTheSinusoidOfThePositionInHundredthsAndZeroPadded) {
  const ag::Tensor pos = ag::Tensor::from_values({1, 2, 3}, {0.1, -0.2, 0.3, 0.0, 0.0, 0.0}, ag::DType::kF32);
  const int64_t d = 32;  // 30 channels encoded (5 per sin/cos pair and axis), 2 zeros
  const ag::Tensor e = object_position_encoding(pos, d);
  ASSERT_EQ(e.shape(), (ag::Shape{1, 2, d}));
  const float* v = e.data<float>();
  // Channel 0 of the x block: sin(x * 100) at the fastest frequency; channel 1 its cosine.
  EXPECT_NEAR(v[0], std::sin(0.1 * kObjectPositionScale), 1e-5);
  EXPECT_NEAR(v[1], std::cos(0.1 * kObjectPositionScale), 1e-5);
  EXPECT_NEAR(v[10], std::sin(-0.2 * kObjectPositionScale), 1e-5) << "the y block starts at d6 / 3";
  EXPECT_EQ(v[30], 0.f);
  EXPECT_EQ(v[31], 0.f);
  // 1 mm apart (0.004 normalised over a 0.5 m range) gives clearly different codes.
  const ag::Tensor near = ag::Tensor::from_values({1, 1, 3}, {0.104, -0.2, 0.3}, ag::DType::kF32);
  EXPECT_GT(std::abs(object_position_encoding(near, d).data<float>()[0] - v[0]), 0.2);
}

TEST(ObjectPositionEncoding, SinusoidalAddsNoParametersAndChangesThePrediction) {
  PolicyConfig linear = small_config("hist-act"), sinusoidal = linear;
  sinusoidal.track.object_position_encoding = "sinusoidal";
  dataset::Sample s = ambiguous_sample(linear, 1, 9);
  s.track_position.assign(s.track_position.size(), 0.3f);
  nn::manual_seed(5);
  ActPolicy a(linear);
  nn::manual_seed(5);
  ActPolicy b(sinusoidal);
  a.eval(), b.eval();
  // Same weights (the encoding has no parameters), so the predictions differ by the encoding alone.
  const auto pa = a.predict(collate({s}, linear, false), 0).to_vector();
  const auto pb = b.predict(collate({s}, sinusoidal, false), 0).to_vector();
  ASSERT_EQ(pa.size(), pb.size());
  double diff = 0;
  for (size_t i = 0; i < pa.size(); ++i) diff = std::max(diff, std::abs(static_cast<double>(pa[i]) - pb[i]));
  EXPECT_GT(diff, 1e-4);
  EXPECT_EQ(a.named_parameters().size(), b.named_parameters().size());
}

// The sample with objects 0 and 1 trading places in every per-object array.
dataset::Sample with_objects_swapped(const dataset::Sample& s) {
  dataset::Sample t = s;
  const size_t per_point = static_cast<size_t>(s.points_per_object) * s.history, per_pos = static_cast<size_t>(s.points_per_object) * 3;
  for (size_t i = 0; i < per_point; ++i) {
    std::swap(t.track_visible[i], t.track_visible[per_point + i]);
    for (int a = 0; a < 3; ++a) std::swap(t.tracks[i * 3 + a], t.tracks[(per_point + i) * 3 + a]);
  }
  for (size_t i = 0; i < per_pos; ++i) std::swap(t.track_position[i], t.track_position[per_pos + i]);
  return t;
}

TEST(ObjectIdentity, WithoutItObjectTokensAreAnUnorderedSetWithItTheSlotCounts) {
  for (const bool identity : {false, true}) {
    PolicyConfig c = small_config("hist-act");
    c.track.object_identity = identity;
    dataset::Sample s = ambiguous_sample(c, 1, 9);
    for (size_t i = 0; i < s.track_position.size(); ++i) s.track_position[i] = i < s.track_position.size() / 2 ? 0.3f : -0.2f;
    nn::manual_seed(7);
    ActPolicy policy(c);
    policy.eval();
    bool has_slot_rows = false;
    for (auto& [name, var] : policy.named_parameters())
      if (name == "obs.object_identity.weight") has_slot_rows = var->shape() == ag::Shape{c.num_objects, c.d_model};
    EXPECT_EQ(has_slot_rows, identity) << "one learned row per object slot, named as PyTorch would";
    const auto a = policy.predict(collate({s}, c, false), 0).to_vector();
    const auto b = policy.predict(collate({with_objects_swapped(s)}, c, false), 0).to_vector();
    ASSERT_EQ(a.size(), b.size());
    double diff = 0;
    for (size_t i = 0; i < a.size(); ++i) diff = std::max(diff, std::abs(static_cast<double>(a[i]) - b[i]));
    if (identity) {
      EXPECT_GT(diff, 1e-4) << "with slot embeddings, which object sits in which slot matters";
    } else {
      EXPECT_LT(diff, 1e-5) << "without them, the policy cannot tell the order of its object tokens";
    }
  }
}

// ACT's CVAE: KL values, the gradient through the reparameterised latent, and the point of the
// latent: two demonstrations that go opposite ways from one observation are each fitted, with
// the latent the style encoder infers from each, where plain ACT can only fit their median.
TEST(ActCvae, KlIsZeroForTheStandardNormalAndHalfTheSquaredMeanPlusTheVarianceTerm) {
  const auto posterior = [](std::vector<double> mean, std::vector<double> log_var) {
    const int64_t n = static_cast<int64_t>(mean.size());
    return ActStyleEncoder::Posterior{Var(ag::Tensor::from_values({1, n}, mean, ag::DType::kF64)),
                                      Var(ag::Tensor::from_values({1, n}, log_var, ag::DType::kF64))};
  };
  EXPECT_NEAR(ActPolicy::kl_to_standard_normal(posterior({0, 0, 0}, {0, 0, 0})).item(), 0.0, 1e-12);
  EXPECT_NEAR(ActPolicy::kl_to_standard_normal(posterior({1, 2}, {0, 0})).item(), 0.5 * (1 + 4), 1e-12);
  EXPECT_NEAR(ActPolicy::kl_to_standard_normal(posterior({0}, {std::log(4.0)})).item(), 0.5 * (4 - std::log(4.0) - 1), 1e-12);
  // Averaged over the batch: two samples, KL 0 and 2.
  const ActStyleEncoder::Posterior two{Var(ag::Tensor::from_values({2, 1}, {0.0, 2.0}, ag::DType::kF64)),
                                       Var(ag::Tensor::zeros({2, 1}, ag::DType::kF64))};
  EXPECT_NEAR(ActPolicy::kl_to_standard_normal(two).item(), 1.0, 1e-12);
}

TEST(ActCvae, KlGradientMatchesFiniteDifferences) {
  Var mean(ag::Tensor::from_values({2, 3}, {0.3, -1.2, 0.7, 2.0, 0.1, -0.4}, ag::DType::kF64), true);
  Var log_var(ag::Tensor::from_values({2, 3}, {-0.5, 0.2, 1.1, 0.0, -2.0, 0.4}, ag::DType::kF64), true);
  const ag::GradcheckResult r =
      ag::check_jacobian({mean, log_var}, [&] { return ActPolicy::kl_to_standard_normal({mean, log_var}); });
  EXPECT_TRUE(r.ok) << r.report;
}

TEST(ActCvae, TheLatentCarriesWhichWayEachDemonstrationWent) {
  nn::manual_seed(3);
  ag::manual_seed(3);
  PolicyConfig c = small_config("act");  // no history: the two samples look the same
  c.act_latent_dim = 4;
  c.act_kl_weight = 1e-3;  // small: in this test the latent must be worth its cost
  ActPolicy policy(c);
  const dataset::Sample left = ambiguous_sample(c, -1, 23), right = ambiguous_sample(c, +1, 23);
  test::fit_batch(policy, collate({left, right}, c, true), 300);
  policy.eval();
  ag::NoGradGuard no_grad;
  // Each sample's own posterior mean reproduces its own chunk.
  for (const dataset::Sample* s : {&left, &right}) {
    const Batch one = collate({*s}, c, true);
    const Var proprio(one.proprio);
    const ActStyleEncoder::Posterior q = policy.style_encoder->forward(proprio, Var(one.actions));
    const auto pred = policy.forward(one, q.mean).data().to_vector();
    const auto target = one.actions.to_vector();
    double l1 = 0;
    for (size_t i = 0; i < pred.size(); ++i) l1 += std::abs(static_cast<double>(pred[i]) - target[i]) / static_cast<double>(pred.size());
    EXPECT_LT(l1, 0.1) << "the latent says which way this demonstration went (the median is 0.5 off)";
  }
  // At inference, "zero" ignores the trial; "sample" holds one prior draw per trial.
  Batch query = collate({left}, c, false);
  const auto predict_in_trial = [&](const ActPolicy& p, uint64_t trial, uint64_t call) {
    query.episode_seed = trial;
    return p.predict(query, call).to_vector();
  };
  EXPECT_EQ(predict_in_trial(policy, 1, 0), predict_in_trial(policy, 2, 5)) << "z = 0 whatever the trial";
  PolicyConfig sampling = c;
  sampling.act_latent_inference = "sample";
  ActPolicy sampler(sampling);
  const auto from = policy.named_parameters();
  const auto to = sampler.named_parameters();
  ASSERT_EQ(from.size(), to.size());
  for (size_t i = 0; i < from.size(); ++i) to[i].second->data() = from[i].second->data();  // same weights
  sampler.eval();
  EXPECT_EQ(predict_in_trial(sampler, 1, 0), predict_in_trial(sampler, 1, 7)) << "one draw for all of a trial's queries";
  EXPECT_NE(predict_in_trial(sampler, 1, 0), predict_in_trial(sampler, 2, 0)) << "another trial, another draw";
  EXPECT_NE(predict_in_trial(sampler, 1, 0), predict_in_trial(policy, 1, 0));
  EXPECT_EQ(policy.predict(query, 0).shape(), (ag::Shape{1, 4, 10}));
  // The CVAE's parameters are named as ACT's.
  std::vector<std::string> names;
  for (const auto& [n, v] : policy.named_parameters()) names.push_back(n);
  for (const char* expected : {"cvae.cls_embed", "cvae.action_proj.weight", "cvae.proprio_proj.weight",
                               "cvae.encoder.layers.1.self_attn.in_proj_weight", "cvae.latent_proj.weight", "latent_out_proj.weight"})
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
}

TEST(ActCvae, ConfigRoundTripsDefaultsOffForOlderConfigsAndRefusesTheDiffusionPolicies) {
  PolicyConfig c = small_config("hist-act");
  c.act_latent_dim = 32;
  c.act_cvae_layers = 3;
  c.act_kl_weight = 5;
  const PolicyConfig back = PolicyConfig::from_json(c.to_json());
  EXPECT_EQ(back.act_latent_dim, 32);
  EXPECT_EQ(back.act_cvae_layers, 3);
  EXPECT_EQ(back.act_kl_weight, 5);
  nlohmann::json older = c.to_json();
  older.erase("act_latent_dim");
  older.erase("act_cvae_layers");
  older.erase("act_kl_weight");
  EXPECT_EQ(PolicyConfig::from_json(older).act_latent_dim, 0) << "a bundle from before the CVAE has none";
  nlohmann::json dp = small_config("hist-dp").to_json();
  dp["act_latent_dim"] = 8;
  try {
    PolicyConfig::from_json(dp, "cfg.json");
    FAIL() << "a diffusion policy with ACT's latent was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("act_latent_dim"), std::string::npos) << e.what();
  }
  nlohmann::json negative = c.to_json();
  negative["act_latent_dim"] = -1;
  EXPECT_THROW(PolicyConfig::from_json(negative), Error);
}

}  // namespace
}  // namespace histpol::policy
