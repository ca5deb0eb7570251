// The wrist camera as a second image (config.wrist_camera): its own encoder and tokens, the
// collated tensor, the config key, and that a policy reads it: two samples alike in everything
// but the wrist image, with different targets, are fitted with it and averaged without it.
#include <gtest/gtest.h>

#include <algorithm>

#include "libcore/base/error.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/policy/act_policy.hpp"
#include "libcore/policy/diffusion_policy.hpp"
#include "libcore/policy/observation_tokens.hpp"
#include "tests/libcore/policy/policy_fixtures.hpp"

namespace histpol::policy {
namespace {

PolicyConfig wrist_config(const std::string& name) {
  PolicyConfig c = test::small_config(name, 4);
  c.wrist_camera = true;
  return c;
}

// The ambiguous observation with a wrist image: dark (sign -1) or bright (+1), target sign * 0.5.
dataset::Sample wrist_sample(const PolicyConfig& c, float sign) {
  dataset::Sample s = test::ambiguous_observation(c, 1, 12);  // the same past for both
  const double level = sign < 0 ? 40 : 220;
  s.wrist_image = cv::Mat(c.image_height, c.image_width, CV_8UC3, cv::Scalar(level, level, level));
  s.actions.assign(static_cast<size_t>(c.horizon) * 10, 0.5f * sign);
  return s;
}

double fit(PolicyConfig c) {
  nn::manual_seed(1);
  ag::manual_seed(1);
  ActPolicy policy(c);
  return test::fit_batch(policy, collate({wrist_sample(c, -1), wrist_sample(c, +1)}, c, true));
}

TEST(WristCamera, ThePolicyReadsTheWristImage) {
  EXPECT_LT(fit(wrist_config("act")), 0.05) << "the wrist image tells the two samples apart";
  PolicyConfig without = wrist_config("act");
  without.wrist_camera = false;
  EXPECT_GT(fit(without), 0.4) << "without it one observation has two targets (L1 optimum: 0.5)";
}

TEST(WristCamera, ItsGridFollowsTheGlobalCamerasInTheTokenSequence) {
  nn::manual_seed(2);
  const PolicyConfig c = wrist_config("hist-act");
  ObservationTokens obs(c);
  ASSERT_TRUE(obs.wrist_image_encoder);
  const Batch batch = collate({wrist_sample(c, 1)}, c, false);
  EXPECT_EQ(batch.wrist_image.shape(), (ag::Shape{1, 3, c.image_height, c.image_width}));
  const Tokens t = obs.forward(batch);
  const int64_t grid = obs.image_encoder->num_tokens();
  EXPECT_EQ(t.tokens.size(1), 1 + 2 * grid + c.num_objects);
  PolicyConfig plain = c;
  plain.wrist_camera = false;
  ObservationTokens without(plain);
  EXPECT_FALSE(without.wrist_image_encoder);
  EXPECT_EQ(without.forward(collate({wrist_sample(plain, 1)}, plain, false)).tokens.size(1), 1 + grid + c.num_objects);
  EXPECT_FALSE(collate({wrist_sample(plain, 1)}, plain, false).wrist_image.defined()) << "a policy without it gets no tensor";
  // Its own weights, under their own names.
  ActPolicy policy(c);
  std::vector<std::string> names;
  for (const auto& [n, v] : policy.named_parameters()) names.push_back(n);
  for (const char* expected : {"obs.wrist_image_encoder.stem.weight", "obs.wrist_image_encoder.pos", "obs.image_encoder.stem.weight"})
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
}

TEST(WristCamera, DiffusionPolicyPredictionsDependOnIt) {
  nn::manual_seed(3);
  const PolicyConfig c = wrist_config("hist-dp");
  DiffusionPolicy policy(c);
  policy.eval();
  const ag::Tensor dark = policy.predict(collate({wrist_sample(c, -1)}, c, false), 5);
  const ag::Tensor bright = policy.predict(collate({wrist_sample(c, +1)}, c, false), 5);
  EXPECT_EQ(dark.shape(), (ag::Shape{1, 4, 10}));
  EXPECT_NE(dark.to_vector(), bright.to_vector()) << "the same noise, another wrist image";
}

TEST(WristCamera, ASampleWithoutTheWristImageIsRefusedWithTheFix) {
  const PolicyConfig c = wrist_config("act");
  dataset::Sample s = wrist_sample(c, 1);
  s.wrist_image = cv::Mat();
  try {
    collate({s}, c, false);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("wrist image"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--wrist-camera"), std::string::npos) << e.what();
  }
  s.wrist_image = cv::Mat(c.image_height / 2, c.image_width, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_THROW(collate({s}, c, false), Error) << "a wrist image of another size";
}

TEST(WristCamera, ConfigRoundTripsDefaultsOffAndNeedsAnImagePolicy) {
  PolicyConfig c = wrist_config("hist-act");
  EXPECT_TRUE(PolicyConfig::from_json(c.to_json()).wrist_camera);
  nlohmann::json old = c.to_json();
  old.erase("wrist_camera");  // configs and bundles from before the key
  EXPECT_FALSE(PolicyConfig::from_json(old).wrist_camera);
  PolicyConfig cloud = test::small_config("hist-rise", 4);
  cloud.wrist_camera = true;
  try {
    cloud.validate("cfg.json");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("wrist_camera"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace histpol::policy
