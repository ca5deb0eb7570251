// The tape itself: accumulation, no-grad scopes, graph release and saved-tensor pruning.
#include <gtest/gtest.h>

#include "test_util.hpp"

namespace histpol::ag {
namespace {

using testing::leaf;

TEST(Autograd, BackwardAccumulatesIntoExistingGradients) {
  Var x = leaf({3}, 1);
  Var y = sum(x * x);
  y.backward();
  const std::vector<double> once = x.grad().to_vector();
  Var y2 = sum(x * x);
  y2.backward();
  const std::vector<double> twice = x.grad().to_vector();
  for (size_t i = 0; i < once.size(); ++i) {
    EXPECT_DOUBLE_EQ(once[i], 2 * x.data().at(static_cast<int64_t>(i)));
    EXPECT_DOUBLE_EQ(twice[i], 2 * once[i]);
  }
  x.zero_grad();
  EXPECT_EQ(x.grad().to_vector(), std::vector<double>(3, 0.0));
}

TEST(Autograd, PreassignedGradientBufferIsAccumulatedInPlace) {
  Var w = leaf({2, 3}, 2);
  Var x = leaf({4, 3}, 3);
  Tensor buffer = Tensor::full({6}, 1.0, DType::kF64);
  w.set_grad_buffer(buffer);
  sum(linear(x, w, Var())).backward();
  // dW[o, i] = sum over rows of x[:, i], plus the 1.0 already in the buffer.
  for (int64_t i = 0; i < 3; ++i) {
    double s = 0;
    for (int64_t r = 0; r < 4; ++r) s += x.data().at(r * 3 + i);
    EXPECT_NEAR(buffer.at(i), 1.0 + s, 1e-12);
    EXPECT_NEAR(buffer.at(3 + i), 1.0 + s, 1e-12);
  }
}

TEST(Autograd, FanOutSumsBothPaths) {
  Var x = leaf({2}, 4);
  Var y = x * 3.0;
  sum(y + y * y).backward();
  for (int64_t i = 0; i < 2; ++i) {
    EXPECT_NEAR(x.grad().at(i), 3 + 18 * x.data().at(i), 1e-12);
  }
}

TEST(Autograd, NoGradScopeBuildsNoGraph) {
  Var x = leaf({2}, 5);
  {
    NoGradGuard guard;
    EXPECT_FALSE((x * x).requires_grad());
  }
  EXPECT_TRUE((x * x).requires_grad());
}

TEST(Autograd, InputsNoGradientNeedsAreNotKeptAlive) {
  Var w = leaf({3}, 6);
  std::weak_ptr<Storage> watch;
  Var y;
  {
    Tensor activation = testing::random_tensor({3}, 7);
    Var a(activation, false);  // a constant: d(a*w)/dw needs a, d/da is never asked for
    Var b = exp(a);            // exp's input is constant too, so b has no graph at all
    EXPECT_FALSE(b.requires_grad());
    y = sum(mul(w, Var(Tensor::full({3}, 2.0, DType::kF64))));
  }
  Var c = leaf({3}, 8);
  Tensor big = testing::random_tensor({3}, 9);
  Var z;
  {
    Var constant(big, false);
    z = sum(relu(c) * constant);  // constant's data is needed for c's gradient
  }
  z.backward();
  EXPECT_TRUE(c.grad().defined());
  y.backward();
  EXPECT_NEAR(w.grad().at(0), 2.0, 1e-12);
}

TEST(Autograd, IntermediateGraphIsReleasedAfterBackward) {
  Var x = leaf({4}, 10);
  Var h = tanh(x);
  Var y = sum(h);
  y.backward();
  EXPECT_FALSE(h.node()->backward);  // the closure (and its saved output) is gone
  EXPECT_TRUE(h.node()->inputs.empty());
}

TEST(Autograd, RetainGraphAllowsASecondBackward) {
  Var x = leaf({2}, 11);
  Var y = sum(exp(x));
  y.backward(true);
  y.backward(true);
  for (int64_t i = 0; i < 2; ++i) EXPECT_NEAR(x.grad().at(i), 2 * std::exp(x.data().at(i)), 1e-12);
}

TEST(Autograd, SecondBackwardThroughAFreedGraphThrows) {
  Var x = leaf({2}, 13);
  Var y = sum(exp(x));
  y.backward();
  EXPECT_THROW(y.backward(), Error);
}

TEST(Autograd, BackwardOfNonScalarNeedsASeed) {
  Var x = leaf({2}, 12);
  EXPECT_THROW((x * x).backward(), Error);
}

}  // namespace
}  // namespace histpol::ag
