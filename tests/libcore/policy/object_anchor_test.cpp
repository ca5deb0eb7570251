// act_object_anchors: HistACT's positions as offsets from a soft choice among the objects. The
// anchor must be the weighted object position (none adding nothing), have exact gradients, be
// named and configured as documented, and let a policy reach an object on layouts it was not
// trained on, which the directly regressed position does not.
#include "libcore/policy/object_anchor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "libcore/autograd/gradcheck.hpp"
#include "libcore/base/error.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/policy/act_policy.hpp"
#include "tests/libcore/policy/policy_fixtures.hpp"

namespace histpol::policy {
namespace {

using ag::DType;
using ag::Tensor;

std::vector<double> uniform(size_t n, uint32_t seed, double lo = -1, double hi = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> d(lo, hi);
  std::vector<double> v(n);
  for (double& x : v) x = d(rng);
  return v;
}

TEST(ObjectAnchor, TheAnchorIsTheWeightedObjectPositionAndNoneAddsNothing) {
  nn::manual_seed(4);
  const int B = 2, H = 3, N = 4, d = 8;
  ObjectAnchor anchor(d);
  const Var queries(Tensor::from_values({B, H, d}, uniform(B * H * d, 1), DType::kF32));
  const Var objects(Tensor::from_values({B, N, d}, uniform(B * N * d, 2), DType::kF32));
  const std::vector<double> p = uniform(B * N * 3, 3);
  const Var positions(Tensor::from_values({B, N, 3}, p, DType::kF32));
  const std::vector<double> w = anchor.weights(queries, objects).data().to_vector();
  const std::vector<double> a = anchor.anchor(queries, objects, positions).data().to_vector();
  ASSERT_EQ(w.size(), static_cast<size_t>(B * H * (N + 1)));
  ASSERT_EQ(a.size(), static_cast<size_t>(B * H * 3));
  for (int b = 0; b < B; ++b)
    for (int q = 0; q < H; ++q) {
      const double* wq = w.data() + (b * H + q) * (N + 1);
      double total = 0;
      for (int i = 0; i <= N; ++i) total += wq[i];
      EXPECT_NEAR(total, 1.0, 1e-6) << "the weights are a distribution over the objects and none";
      EXPECT_GT(wq[N], 0.0);
      for (int k = 0; k < 3; ++k) {
        double expected = 0;
        for (int i = 0; i < N; ++i) expected += wq[i] * p[(b * N + i) * 3 + k];
        EXPECT_NEAR(a[(b * H + q) * 3 + k], expected, 1e-5)
            << "sample " << b << " query " << q << " axis " << k;
      }
    }
  // All the weight on "none" (its bias far above every score): the anchor is the origin.
  anchor.none.bias.data().fill(60.0);
  for (double x : anchor.anchor(queries, objects, positions).data().to_vector())
    EXPECT_NEAR(x, 0.0, 1e-6);
}

TEST(ObjectAnchor, JacobianMatchesFiniteDifferences) {
  nn::manual_seed(12);
  nn::DefaultDTypeGuard f64(DType::kF64);
  ObjectAnchor anchor(6);
  ag::Var queries(Tensor::from_values({2, 3, 6}, uniform(36, 5), DType::kF64), true);
  ag::Var objects(Tensor::from_values({2, 4, 6}, uniform(48, 6), DType::kF64), true);
  ag::Var positions(Tensor::from_values({2, 4, 3}, uniform(24, 7), DType::kF64), true);
  std::vector<ag::Var> leaves = {queries, objects, positions};
  for (ag::Var* p : anchor.parameters()) leaves.push_back(*p);
  const auto r =
      ag::check_jacobian(leaves, [&] { return anchor.anchor(queries, objects, positions); });
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_GT(r.checked, 200);
}

PolicyConfig anchored_config(bool anchors) {
  PolicyConfig c = test::small_config("hist-act", 2);
  c.use_image = false;
  c.act_object_anchors = anchors;
  return c;
}

TEST(ObjectAnchor, ParametersAreNamedAndTheKeyRoundTripsAndIsRefusedWhereItCannotApply) {
  ActPolicy policy(anchored_config(true));
  std::vector<std::string> names;
  for (const auto& [n, v] : policy.named_parameters()) names.push_back(n);
  for (const char* expected :
       {"anchor.query.weight", "anchor.key.bias", "anchor.none.weight", "anchor.none.bias"})
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
  for (const auto& [n, v] : ActPolicy(anchored_config(false)).named_parameters())
    EXPECT_EQ(n.find("anchor"), std::string::npos) << n;

  EXPECT_TRUE(PolicyConfig::from_json(anchored_config(true).to_json()).act_object_anchors);
  nlohmann::json old = anchored_config(true).to_json();
  old.erase("act_object_anchors");  // bundles from before the key regress the position directly
  EXPECT_FALSE(PolicyConfig::from_json(old).act_object_anchors);
  auto refused = [](nlohmann::json j, const std::string& words) {
    try {
      PolicyConfig::from_json(j, "cfg.json");
      ADD_FAILURE() << "accepted " << j.dump();
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("act_object_anchors"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  nlohmann::json act = test::small_config("act", 2).to_json();
  act["act_object_anchors"] = true;
  refused(act, "hist-act only");
  nlohmann::json dp = test::small_config("hist-dp", 2).to_json();
  dp["act_object_anchors"] = true;
  refused(dp, "hist-act only");
  nlohmann::json no_position = anchored_config(true).to_json();
  no_position["track"]["object_position"] = false;
  refused(no_position, "track.object_position");
}

// Object 0 moved and then stood still (its history tells it from object 1, which never moved);
// both now stand at random places. The target: 5 cm (normalised 0.1) beside object 0, for every
// query. Trained on `train` layouts, measured on others.
dataset::Sample reach(const PolicyConfig& c, std::mt19937& rng) {
  std::uniform_real_distribution<float> place(-0.6f, 0.6f);
  dataset::Sample s = test::ambiguous_observation(c, 1, 10);
  float centre[2][3];
  for (auto& o : centre) o[0] = place(rng), o[1] = place(rng), o[2] = 0.5f * place(rng);
  for (int o = 0; o < 2; ++o)
    for (int k = 0; k < c.points_per_object; ++k)
      for (int a = 0; a < 3; ++a)
        s.track_position[(o * c.points_per_object + k) * 3 + a] =
            centre[o][a] + (a == 1 ? 0.01f * k : 0.f);
  s.actions.assign(static_cast<size_t>(c.horizon) * 10, 0.f);
  for (int q = 0; q < c.horizon; ++q)
    for (int a = 0; a < 3; ++a)
      s.actions[q * 10 + a] = centre[0][a] + (a == 0 ? 0.1f : 0.f) + (a == 1 ? 0.01f : 0.f);
  return s;
}

// The mean absolute error of the held-out positions (normalised units).
double held_out_reach_error(bool anchors) {
  nn::manual_seed(2);
  ag::manual_seed(2);
  const PolicyConfig c = anchored_config(anchors);
  std::mt19937 rng(7);
  std::vector<dataset::Sample> train, held_out;
  for (int i = 0; i < 12; ++i) train.push_back(reach(c, rng));
  for (int i = 0; i < 12; ++i) held_out.push_back(reach(c, rng));
  ActPolicy policy(c);
  test::fit_batch(policy, collate(train, c, true), 300);
  const Batch b = collate(held_out, c, true);
  const std::vector<double> predicted = policy.predict(b, 0).to_vector();
  double error = 0;
  for (int i = 0; i < b.size; ++i)
    for (int q = 0; q < c.horizon; ++q)
      for (int a = 0; a < 3; ++a)
        error +=
            std::abs(predicted[(i * c.horizon + q) * 10 + a] - held_out[i].actions[q * 10 + a]);
  return error / (b.size * c.horizon * 3);
}

TEST(ObjectAnchor, APolicyReachesAnObjectOnLayoutsItWasNotTrainedOn) {
  const double with = held_out_reach_error(true), without = held_out_reach_error(false);
  EXPECT_LT(with, 0.03)
      << "anchored: the choice of object plus a constant offset holds for any layout";
  EXPECT_GT(without, 2 * with)
      << "regressed directly from 12 layouts, the position does not generalise as well";
  RecordProperty("held_out_error_with", std::to_string(with));
  RecordProperty("held_out_error_without", std::to_string(without));
  std::printf("held-out reach error (normalised): anchored %.4f, regressed %.4f\n", with, without);
}

}  // namespace
}  // namespace histpol::policy
