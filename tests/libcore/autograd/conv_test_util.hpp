// Shared by the convolution kernel tests: one convolution's forward and all three gradients on
// a chosen path, and a comparison whose tolerance scales with the largest magnitude.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "libcore/autograd/conv_kernel.hpp"
#include "test_util.hpp"

namespace histpol::ag::testing {

struct ConvCase {
  Shape x, w;
  int64_t stride, padding;
  bool bias;
};

struct ConvResult {
  std::vector<double> y, dx, dw, db;
};

// Forward and all three gradients of sum(conv(x, w, b) * r) in float32 on `path`; the inputs
// are drawn from seeds seed .. seed + 3.
inline ConvResult run_conv(const ConvCase& c, detail::ConvPath path, bool one_d = false, bool x_grad = true,
                           uint32_t seed = 21) {
  detail::set_conv_path(path);
  Var x(random_tensor(c.x, seed, -1, 1, DType::kF32), x_grad);
  Var w(random_tensor(c.w, seed + 1, -1, 1, DType::kF32), true);
  Var b = c.bias ? Var(random_tensor({c.w[0]}, seed + 2, -1, 1, DType::kF32), true) : Var();
  Var y = one_d ? conv1d(x, w, b, c.stride, c.padding) : conv2d(x, w, b, c.stride, c.padding);
  Var r(random_tensor(y.shape(), seed + 3, -1, 1, DType::kF32));
  sum(y * r).backward();
  detail::set_conv_path(detail::ConvPath::kAuto);
  return {y.data().to_vector(), x_grad ? x.grad().to_vector() : std::vector<double>{}, w.grad().to_vector(),
          c.bias ? b.grad().to_vector() : std::vector<double>{}};
}

// Float32 sums in a different order: the tolerance scales with the largest magnitude.
inline void expect_near(const std::vector<double>& got, const std::vector<double>& want, double tol, const char* what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  double scale = 1;
  for (double v : want) scale = std::max(scale, std::abs(v));
  for (size_t i = 0; i < got.size(); ++i) {
    ASSERT_NEAR(got[i], want[i], tol * scale) << what << " at " << i;
  }
}

}  // namespace histpol::ag::testing
