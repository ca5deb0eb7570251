// squaredcos_cap_v2 betas, forward noising and DDIM sampling, in double precision internally.
#include "libcore/policy/diffusion_schedule.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "libcore/base/error.hpp"

namespace histpol::policy {

namespace {

double alpha_bar(double s) {
  const double c = std::cos((s + 0.008) / 1.008 * std::numbers::pi / 2);
  return c * c;
}

uint64_t splitmix64(uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// A uniform double in (0, 1) from (seed, counter).
double uniform01(uint64_t seed, uint64_t counter) {
  const uint64_t bits = splitmix64(splitmix64(seed) ^ (counter * 0xD1B54A32D192ED03ull));
  return (static_cast<double>(bits >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

template <class F>
ag::Tensor map_elements(const ag::Tensor& like, F f) {
  ag::Tensor out = ag::Tensor::empty(like.shape(), like.dtype());
  const int64_t n = like.numel();
  if (like.dtype() == ag::DType::kF64) {
    double* o = out.data<double>();
    for (int64_t i = 0; i < n; ++i) o[i] = f(i);
  } else {
    float* o = out.data<float>();
    for (int64_t i = 0; i < n; ++i) o[i] = static_cast<float>(f(i));
  }
  return out;
}

double element(const ag::Tensor& t, int64_t i) {
  return t.dtype() == ag::DType::kF64 ? t.data<double>()[i] : static_cast<double>(t.data<float>()[i]);
}

}  // namespace

NoiseSchedule::NoiseSchedule(int T) {
  if (T < 2) throw Error("diffusion: at least 2 training timesteps are needed (got " + std::to_string(T) + ")");
  double cumprod = 1.0;
  for (int i = 0; i < T; ++i) {
    const double beta = std::min(1.0 - alpha_bar(static_cast<double>(i + 1) / T) / alpha_bar(static_cast<double>(i) / T), 0.999);
    betas_.push_back(beta);
    cumprod *= 1.0 - beta;
    alphas_cumprod_.push_back(cumprod);
  }
}

ag::Tensor NoiseSchedule::add_noise(const ag::Tensor& x0, const ag::Tensor& noise, const std::vector<int>& t) const {
  const int64_t B = x0.size(0), per = x0.numel() / std::max<int64_t>(1, B);
  if (noise.shape() != x0.shape() || static_cast<int64_t>(t.size()) != B) throw Error("diffusion add_noise: shapes disagree");
  return map_elements(x0, [&](int64_t i) {
    const double a = alphas_cumprod_.at(static_cast<size_t>(t[static_cast<size_t>(i / per)]));
    return std::sqrt(a) * element(x0, i) + std::sqrt(1.0 - a) * element(noise, i);
  });
}

std::vector<int> NoiseSchedule::ddim_timesteps(int steps) const {
  const int T = train_steps();
  if (steps < 1 || steps > T) throw Error("diffusion: inference steps must be in [1, " + std::to_string(T) + "]");
  const int ratio = T / steps;
  std::vector<int> ts;
  for (int i = steps - 1; i >= 0; --i) ts.push_back(i * ratio);
  return ts;
}

ag::Tensor NoiseSchedule::ddim_step(const ag::Tensor& x_t, const ag::Tensor& eps, int t, int t_prev) const {
  const double a_t = alphas_cumprod_.at(static_cast<size_t>(t));
  const double a_prev = t_prev >= 0 ? alphas_cumprod_.at(static_cast<size_t>(t_prev)) : 1.0;  // set_alpha_to_one
  const double sa = std::sqrt(a_t), sb = std::sqrt(1.0 - a_t), sp = std::sqrt(a_prev), sd = std::sqrt(1.0 - a_prev);
  return map_elements(x_t, [&](int64_t i) {
    const double e = element(eps, i);
    const double x0 = estimate_x0(element(x_t, i), e, sa, sb);
    return sp * x0 + sd * e;  // eta = 0: no fresh noise; the direction uses the predicted epsilon
  });
}

ag::Tensor NoiseSchedule::ddim_sample(ag::Tensor x, int steps, const std::function<ag::Tensor(const ag::Tensor&, int)>& eps_fn) const {
  const std::vector<int> ts = ddim_timesteps(steps);
  const int ratio = train_steps() / steps;
  for (int t : ts) x = ddim_step(x, eps_fn(x, t), t, t - ratio);
  return x;
}

ag::Tensor gaussian_noise(ag::Shape shape, uint64_t seed, ag::DType dtype) {
  ag::Tensor like = ag::Tensor::empty(std::move(shape), dtype);
  return map_elements(like, [&](int64_t i) {  // Box-Muller, one pair of uniforms per element
    const double u1 = uniform01(seed, 2 * static_cast<uint64_t>(i)), u2 = uniform01(seed, 2 * static_cast<uint64_t>(i) + 1);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  });
}

std::vector<int> uniform_timesteps(int64_t batch, int train_steps, uint64_t seed) {
  std::vector<int> t(static_cast<size_t>(batch));
  for (int64_t i = 0; i < batch; ++i)
    t[static_cast<size_t>(i)] = std::min(train_steps - 1, static_cast<int>(uniform01(seed ^ 0x7F4A7C159E3779B9ull, static_cast<uint64_t>(i)) * train_steps));
  return t;
}

}  // namespace histpol::policy
