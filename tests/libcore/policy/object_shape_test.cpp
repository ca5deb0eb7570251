// track.object_shape: the PointNet over each object's current points. It must not depend on the
// points' order or on where the object is, must depend on how the object stands, must have exact
// gradients, and must let a policy tell apart two observations that differ only in an object's
// orientation, which the object token without it cannot.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "libcore/autograd/gradcheck.hpp"
#include "libcore/base/error.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/policy/act_policy.hpp"
#include "libcore/policy/object_shape_encoder.hpp"
#include "tests/libcore/policy/policy_fixtures.hpp"

namespace histpol::policy {
namespace {

using ag::DType;
using ag::Tensor;

PolicyConfig shape_config(bool object_shape) {
  PolicyConfig c = test::small_config("hist-act", 4);
  c.track.object_shape = object_shape;
  return c;
}

// Object 0's K = 3 points in a row through (0.1, -0.2, 0.05) (normalised units), along x
// (yaw 0) or along y (yaw 90 degrees); object 1 elsewhere. The history is the same either way:
// tracks are relative to their first position, and nothing moved.
dataset::Sample standing(const PolicyConfig& c, double yaw_rad, float target) {
  dataset::Sample s = test::ambiguous_observation(c, 1, 10);
  const float spread[3] = {-0.05f, 0.f, 0.05f};
  for (int k = 0; k < 3; ++k) {
    float* p = s.track_position.data() + k * 3;
    p[0] = 0.1f + spread[k] * static_cast<float>(std::cos(yaw_rad));
    p[1] = -0.2f + spread[k] * static_cast<float>(std::sin(yaw_rad));
    p[2] = 0.05f;
    float* q = s.track_position.data() + (3 + k) * 3;
    q[0] = -0.3f + 0.02f * static_cast<float>(k), q[1] = 0.4f, q[2] = 0.f;
  }
  s.actions.assign(static_cast<size_t>(c.horizon) * 10, target);
  return s;
}

std::vector<double> feature(const ObjectShapeEncoder& encoder, const Batch& batch) {
  return encoder.forward(Var(batch.object_points)).data().to_vector();
}

double max_difference(const std::vector<double>& a, const std::vector<double>& b) {
  double d = 0;
  for (size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(a[i] - b[i]));
  return d;
}

TEST(ObjectShape, TheBatchHoldsEachPointsOffsetFromItsObjectsMeanScaled) {
  const PolicyConfig c = shape_config(true);
  const Batch b = collate({standing(c, 0.0, 0)}, c, false);
  ASSERT_EQ(b.object_points.shape(), (ag::Shape{1, 2, 3, 3}));
  const float* o = b.object_points.data<float>();
  // Object 0: x offsets -0.05, 0, 0.05 times the scale; y and z offsets zero.
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(o[k * 3 + 0], (k - 1) * 0.05 * kObjectShapeScale, 1e-5) << "point " << k;
    EXPECT_NEAR(o[k * 3 + 1], 0, 1e-6);
    EXPECT_NEAR(o[k * 3 + 2], 0, 1e-6);
  }
  EXPECT_NEAR(b.object_position.data<float>()[0], 0.1, 1e-6) << "the mean stays the object's position";
  EXPECT_FALSE(collate({standing(shape_config(false), 0.0, 0)}, shape_config(false), false).object_points.defined())
      << "without the key the batch carries no points";
}

TEST(ObjectShape, TheFeatureIgnoresOrderAndPlaceButSeesHowTheObjectStands) {
  nn::manual_seed(3);
  const PolicyConfig c = shape_config(true);
  ObjectShapeEncoder encoder(c.track.dim, c.d_model);
  const dataset::Sample base = standing(c, 0.3, 0);
  const auto reference = feature(encoder, collate({base}, c, false));
  ASSERT_EQ(reference.size(), static_cast<size_t>(2 * c.d_model));

  dataset::Sample reordered = base;  // object 0's points 0 and 2 trade places
  std::swap_ranges(reordered.track_position.begin(), reordered.track_position.begin() + 3, reordered.track_position.begin() + 6);
  EXPECT_LT(max_difference(reference, feature(encoder, collate({reordered}, c, false))), 1e-6);

  dataset::Sample moved = base;  // every point of object 0 shifted by the same amount
  for (int k = 0; k < 3; ++k) moved.track_position[k * 3 + 0] += 0.25f, moved.track_position[k * 3 + 1] -= 0.1f;
  EXPECT_LT(max_difference(reference, feature(encoder, collate({moved}, c, false))), 1e-5);

  const auto turned = feature(encoder, collate({standing(c, 0.3 + M_PI / 2, 0)}, c, false));
  double object0 = 0, object1 = 0;
  for (int i = 0; i < c.d_model; ++i) {
    object0 = std::max(object0, std::abs(static_cast<double>(reference[i]) - turned[i]));
    object1 = std::max(object1, std::abs(static_cast<double>(reference[c.d_model + i]) - turned[c.d_model + i]));
  }
  EXPECT_GT(object0, 1e-3) << "a quarter turn of the object changes its feature";
  EXPECT_EQ(object1, 0.0) << "and only that object's";
}

TEST(ObjectShape, JacobianMatchesFiniteDifferences) {
  nn::manual_seed(12);
  nn::DefaultDTypeGuard f64(DType::kF64);
  ObjectShapeEncoder encoder(4, 6);
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> d(-1, 1);
  std::vector<double> v(1 * 2 * 4 * 3);
  for (double& x : v) x = d(rng);  // distinct values: no ties at the max
  ag::Var offsets(Tensor::from_values({1, 2, 4, 3}, v, DType::kF64), true);
  std::vector<ag::Var> leaves = {offsets};
  for (ag::Var* p : encoder.parameters()) leaves.push_back(*p);
  const auto r = ag::check_jacobian(leaves, [&] { return encoder.forward(offsets); });
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_GT(r.checked, 100);
}

TEST(ObjectShape, ParametersAreNamedAsPyTorchWouldAndTheKeyRoundTrips) {
  ActPolicy policy(shape_config(true));
  std::vector<std::string> names;
  for (const auto& [n, v] : policy.named_parameters()) names.push_back(n);
  for (const char* expected : {"obs.object_shape.point_mlp.0.weight", "obs.object_shape.point_mlp.2.bias", "obs.object_shape.proj.weight"})
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
  ActPolicy without(shape_config(false));
  for (const auto& [n, v] : without.named_parameters()) EXPECT_EQ(n.find("object_shape"), std::string::npos) << n;

  EXPECT_TRUE(PolicyConfig::from_json(shape_config(true).to_json()).track.object_shape);
  nlohmann::json old = shape_config(true).to_json();
  old["track"].erase("object_shape");  // bundles from before the key: no shape feature
  EXPECT_FALSE(PolicyConfig::from_json(old).track.object_shape);
  nlohmann::json bad = shape_config(false).to_json();
  bad["track"]["object_shape"] = 1.5;
  try {
    PolicyConfig::from_json(bad, "cfg.json");
    ADD_FAILURE() << "accepted a number";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("track.object_shape"), std::string::npos) << e.what();
  }
}

// The same image, proprioception, history and object positions; only object 0's orientation
// differs, and so does the target. The object token without the shape feature sees one input
// with two targets (L1 optimum 0.5); with it, both are fitted.
double orientation_fit_loss(bool object_shape) {
  nn::manual_seed(1);
  ag::manual_seed(1);
  const PolicyConfig c = shape_config(object_shape);
  ActPolicy policy(c);
  return test::fit_batch(policy, collate({standing(c, 0.0, -0.5f), standing(c, M_PI / 2, 0.5f)}, c, true), 200);
}

TEST(ObjectShape, APolicyTellsTwoOrientationsApartOnlyWithIt) {
  const double with = orientation_fit_loss(true), without = orientation_fit_loss(false);
  EXPECT_LT(with, 0.05) << "the shape feature separates the two orientations";
  EXPECT_GT(without, 0.4) << "the mean-of-tracks token cannot: one input, two targets";
}

}  // namespace
}  // namespace histpol::policy
