// Policies without the image (policy.use_image false) and samples whose image is dropped
// (Batch::image_dropped, train.image_dropout): the token sequence, the config key, and that a
// dropped image is invisible. A policy with its image tokens padded must give exactly what the
// same weights give with no image tokens at all, and a kept sample what it gives unmasked.
#include <gtest/gtest.h>

#include <map>

#include "libcore/base/error.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/policy/act_policy.hpp"
#include "libcore/policy/diffusion_policy.hpp"
#include "libcore/policy/observation_tokens.hpp"
#include "tests/libcore/policy/policy_fixtures.hpp"

namespace histpol::policy {
namespace {

// The ambiguous observation with an image of its own grey level and a past of its own sign.
dataset::Sample sample_with_image(const PolicyConfig& c, float sign, double level) {
  dataset::Sample s = test::ambiguous_observation(c, sign, 14);
  s.image = cv::Mat(c.image_height, c.image_width, CV_8UC3, cv::Scalar(level, 255 - level, level / 2));
  return s;
}

ag::Tensor mask(std::initializer_list<uint8_t> dropped) {
  ag::Tensor m = ag::Tensor::zeros({static_cast<int64_t>(dropped.size())}, ag::DType::kU8);
  int64_t i = 0;
  for (uint8_t d : dropped) m.data<uint8_t>()[i++] = d;
  return m;
}

// Copies every parameter `to` has from `from`, by name (the image encoder is the one `to` lacks).
void copy_shared_parameters(Policy& from, Policy& to) {
  std::map<std::string, Var*> source;
  for (auto& [name, var] : from.named_parameters()) source[name] = var;
  for (auto& [name, var] : to.named_parameters()) {
    ASSERT_TRUE(source.count(name)) << name;
    var->data().copy_from(source[name]->data());
  }
}

void expect_rows_near(const ag::Tensor& a, int64_t row_a, const ag::Tensor& b, int64_t row_b, const char* what) {
  const int64_t n = a.numel() / a.size(0);
  for (int64_t i = 0; i < n; ++i)
    ASSERT_NEAR(a.data<float>()[row_a * n + i], b.data<float>()[row_b * n + i], 2e-5) << what << ", element " << i;
}

TEST(UseImage, WithoutItTheSequenceHasNoImageGridAndTheCnnIsNotBuilt) {
  nn::manual_seed(4);
  PolicyConfig c = test::small_config("hist-act", 4);
  ObservationTokens with(c);
  c.use_image = false;
  ObservationTokens without(c);
  EXPECT_FALSE(without.image_encoder);
  const Batch batch = collate({sample_with_image(c, 1, 50)}, c, false);
  EXPECT_EQ(without.forward(batch).tokens.size(1), 1 + c.num_objects) << "proprioception and the objects";
  EXPECT_EQ(with.forward(batch).tokens.size(1), 1 + with.image_encoder->num_tokens() + c.num_objects);
  ActPolicy policy(c);
  for (const auto& [name, var] : policy.named_parameters()) EXPECT_EQ(name.find("image_encoder"), std::string::npos) << name;
  // Its predictions ignore the image: two images, one answer.
  policy.eval();
  const ag::Tensor dark = policy.predict(collate({sample_with_image(c, 1, 20)}, c, false), 0);
  const ag::Tensor bright = policy.predict(collate({sample_with_image(c, 1, 230)}, c, false), 0);
  EXPECT_EQ(dark.to_vector(), bright.to_vector());
}

TEST(UseImage, TheKeyRoundTripsAndIsRefusedWhereItLeavesNothingOrHasNoImage) {
  PolicyConfig c = test::small_config("hist-dp", 4);
  c.use_image = false;
  EXPECT_FALSE(PolicyConfig::from_json(c.to_json()).use_image);
  EXPECT_TRUE(PolicyConfig::from_json(test::small_config("hist-dp", 4).to_json()).use_image);
  auto refused = [](PolicyConfig bad, const std::string& words) {
    bad.use_image = false;
    try {
      bad.validate("cfg.json");
      ADD_FAILURE() << "accepted " << bad.policy;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("use_image"), std::string::npos) << e.what();
    }
  };
  refused(test::small_config("act", 4), "only the proprioception");
  refused(test::small_config("dp", 4), "only the proprioception");
  refused(test::small_config("hist-rise", 4), "image policies");
  PolicyConfig wrist = test::small_config("hist-act", 4);
  wrist.wrist_camera = true;
  refused(wrist, "wrist_camera");
}

// The dropped sample's prediction equals the no-image policy's with the same weights; the kept
// one equals the unmasked policy's. Both in one batch, so the mask is per sample.
void expect_dropping_equals_leaving_out(const std::string& name) {
  nn::manual_seed(5);
  PolicyConfig c = test::small_config(name, 4);
  std::unique_ptr<Policy> with = make_policy(c);
  PolicyConfig no_image = c;
  no_image.use_image = false;
  std::unique_ptr<Policy> without = make_policy(no_image);
  copy_shared_parameters(*with, *without);
  with->eval();
  without->eval();
  const std::vector<dataset::Sample> samples = {sample_with_image(c, -1, 30), sample_with_image(c, 1, 200)};
  Batch batch = collate(samples, c, false);
  batch.seed = 11;
  const ag::Tensor unmasked = with->predict(batch, 11);
  const ag::Tensor left_out = without->predict(batch, 11);
  batch.image_dropped = mask({1, 0});
  const ag::Tensor mixed = with->predict(batch, 11);
  expect_rows_near(mixed, 0, left_out, 0, "dropped sample against the no-image policy");
  expect_rows_near(mixed, 1, unmasked, 1, "kept sample against the unmasked policy");
  // The mask matters: the dropped sample's image did change its prediction.
  bool differs = false;
  for (int64_t i = 0; i < unmasked.numel() / 2; ++i) differs |= std::abs(unmasked.data<float>()[i] - mixed.data<float>()[i]) > 1e-4;
  EXPECT_TRUE(differs) << name << ": the image had no effect to drop";
}

TEST(ImageDropout, ADroppedImageIsExactlyAnImageLeftOutAndOnlyForThatSample) {
  expect_dropping_equals_leaving_out("hist-act");
  expect_dropping_equals_leaving_out("hist-dp");
}

TEST(ImageDropout, TheLossTrainsThroughTheKeptImagesOnly) {
  nn::manual_seed(6);
  const PolicyConfig c = test::small_config("hist-act", 4);
  ActPolicy policy(c);
  std::vector<dataset::Sample> samples = {sample_with_image(c, -1, 30), sample_with_image(c, 1, 200)};
  for (auto& s : samples) s.actions.assign(static_cast<size_t>(c.horizon) * 10, 0.3f);
  Batch batch = collate(samples, c, true);
  auto image_gradient = [&](std::initializer_list<uint8_t> dropped) {
    batch.image_dropped = mask(dropped);
    for (auto& [name, var] : policy.named_parameters()) var->zero_grad();
    policy.loss(batch).backward();
    double sum = 0;
    for (auto& [name, var] : policy.named_parameters())
      if (name.find("image_encoder") != std::string::npos && var->grad().defined())
        for (int64_t i = 0; i < var->grad().numel(); ++i) sum += std::abs(var->grad().data<float>()[i]);
    return sum;
  };
  EXPECT_EQ(image_gradient({1, 1}), 0.0) << "no image seen, no gradient into the CNN";
  EXPECT_GT(image_gradient({1, 0}), 0.0);
}

}  // namespace
}  // namespace histpol::policy
