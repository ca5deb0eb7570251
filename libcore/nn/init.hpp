// Parameter initialisation: the RNG modules draw from at construction, the default dtype they
// are built in, and PyTorch's default init schemes.
#pragma once

#include <cstdint>

#include "libcore/autograd/tensor.hpp"

namespace histpol::nn {

using ag::DType;
using ag::Shape;
using ag::Tensor;

// Reseeds the construction RNG; building the same modules in the same order then gives the
// same weights.
void manual_seed(uint64_t seed);

DType default_dtype();
// Builds modules in `dtype` within its scope (float64 for gradient checks).
class DefaultDTypeGuard {
 public:
  explicit DefaultDTypeGuard(ag::DType dtype);
  ~DefaultDTypeGuard();
  DefaultDTypeGuard(const DefaultDTypeGuard&) = delete;
  DefaultDTypeGuard& operator=(const DefaultDTypeGuard&) = delete;

 private:
  ag::DType previous_;
};

namespace init {
ag::Tensor uniform(ag::Shape shape, double lo, double hi);
ag::Tensor normal(ag::Shape shape, double mean, double stddev);
ag::Tensor constant(ag::Shape shape, double value);
// U(-1/sqrt(fan_in), 1/sqrt(fan_in)): torch's Linear/Conv default (kaiming_uniform, a=sqrt(5)).
ag::Tensor fan_in_uniform(ag::Shape shape, int64_t fan_in);
// U(-a, a), a = sqrt(6 / (fan_in + fan_out)) (torch.nn.init.xavier_uniform_).
ag::Tensor xavier_uniform(ag::Shape shape, int64_t fan_in, int64_t fan_out);
}  // namespace init

}  // namespace histpol::nn
