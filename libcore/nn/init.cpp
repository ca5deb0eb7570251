// A process-wide construction RNG (mt19937_64) and the init schemes drawn from it.
#include "libcore/nn/init.hpp"

#include <cmath>
#include <random>

namespace histpol::nn {
namespace {
std::mt19937_64& rng() {
  static std::mt19937_64 engine(0);
  return engine;
}
thread_local DType t_default_dtype = DType::kF32;
}  // namespace

void manual_seed(uint64_t seed) { rng().seed(seed); }
DType default_dtype() { return t_default_dtype; }
DefaultDTypeGuard::DefaultDTypeGuard(DType dtype) : previous_(t_default_dtype) {
  t_default_dtype = dtype;
}
DefaultDTypeGuard::~DefaultDTypeGuard() { t_default_dtype = previous_; }

namespace init {

Tensor uniform(Shape shape, double lo, double hi) {
  std::uniform_real_distribution<double> dist(lo, hi);
  std::vector<double> v(static_cast<size_t>(ag::shape_numel(shape)));
  for (double& x : v) x = dist(rng());
  return Tensor::from_values(std::move(shape), v, t_default_dtype);
}

Tensor normal(Shape shape, double mean, double stddev) {
  std::normal_distribution<double> dist(mean, stddev);
  std::vector<double> v(static_cast<size_t>(ag::shape_numel(shape)));
  for (double& x : v) x = dist(rng());
  return Tensor::from_values(std::move(shape), v, t_default_dtype);
}

Tensor constant(Shape shape, double value) {
  return Tensor::full(std::move(shape), value, t_default_dtype);
}

Tensor fan_in_uniform(Shape shape, int64_t fan_in) {
  const double bound = fan_in > 0 ? 1.0 / std::sqrt(static_cast<double>(fan_in)) : 0.0;
  return uniform(std::move(shape), -bound, bound);
}

Tensor xavier_uniform(Shape shape, int64_t fan_in, int64_t fan_out) {
  const double a = std::sqrt(6.0 / static_cast<double>(fan_in + fan_out));
  return uniform(std::move(shape), -a, a);
}

}  // namespace init
}  // namespace histpol::nn
