// Shared helpers for the autograd tests: seeded random tensors and a gradcheck assertion.
#pragma once

#include <gtest/gtest.h>

#include <random>

#include "libcore/autograd/gradcheck.hpp"
#include "libcore/autograd/ops.hpp"

namespace histpol::ag::testing {

inline Tensor random_tensor(Shape shape, uint32_t seed, double lo = -1.0, double hi = 1.0,
                            DType dtype = DType::kF64) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> dist(lo, hi);
  std::vector<double> v(static_cast<size_t>(shape_numel(shape)));
  for (double& x : v) x = dist(rng);
  return Tensor::from_values(std::move(shape), v, dtype);
}

inline Var leaf(Shape shape, uint32_t seed, double lo = -1.0, double hi = 1.0) {
  return Var(random_tensor(std::move(shape), seed, lo, hi), true);
}

#define EXPECT_GRADCHECK(leaves, fn)                                         \
  do {                                                                       \
    const auto r_ = ::histpol::ag::check_jacobian(leaves, fn);               \
    EXPECT_TRUE(r_.ok) << r_.report << " (max error " << r_.max_abs_error << ")"; \
    EXPECT_GT(r_.checked, 0);                                                \
  } while (0)

}  // namespace histpol::ag::testing
