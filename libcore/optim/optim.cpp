// Optimiser updates as fused element-wise loops over the flat buffers.
#include "libcore/optim/optim.hpp"

#include <cmath>
#include <vector>

#include "libcore/autograd/parallel.hpp"

namespace histpol::optim {

using ag::parallel_for;
constexpr int64_t kGrain = 16384;

AdamW::AdamW(nn::FlatParameters& params, AdamWOptions options)
    : params_(params), options_(options) {
  const auto dtype = params.values().dtype();
  m_ = Tensor::zeros({params.size()}, dtype);
  v_ = Tensor::zeros({params.size()}, dtype);
  decay_ = Tensor::full({params.size()}, 1.0, dtype);
}

void AdamW::set_weight_decay_filter(const std::function<bool(const std::string&)>& decays) {
  for (const auto& e : params_.entries()) {
    decay_.flat_view(e.offset, e.shape).fill(decays(e.name) ? 1.0 : 0.0);
  }
}

namespace {

// One AdamW update of elements [s, e). The buffers never overlap (restrict), and sqrt sets no
// errno (-fno-math-errno; v >= 0), so the loop vectorises with the scalar loop's arithmetic.
template <class T>
void adamw_update(int64_t s, int64_t e, T* __restrict p, T* __restrict m, T* __restrict v,
                  const T* __restrict g, const T* __restrict decay, T b1, T b2, T eps,
                  T step_size, T sqrt_bc2, T lr_wd) {
  for (int64_t i = s; i < e; ++i) {
    const T pi = p[i] - lr_wd * decay[i] * p[i];
    const T mi = b1 * m[i] + (1 - b1) * g[i];
    const T vi = b2 * v[i] + (1 - b2) * g[i] * g[i];
    m[i] = mi;
    v[i] = vi;
    p[i] = pi - step_size * mi / (std::sqrt(vi) / sqrt_bc2 + eps);
  }
}

}  // namespace

void AdamW::step() {
  ++steps_;
  const AdamWOptions o = options_;
  const double bc1 = 1.0 - std::pow(o.beta1, static_cast<double>(steps_));
  const double bc2 = 1.0 - std::pow(o.beta2, static_cast<double>(steps_));
  ag::dispatch_float(m_.dtype(), [&]<class T>() {
    T* p = params_.values().data<T>();
    const T* g = params_.grads().data<T>();
    T* m = m_.data<T>();
    T* v = v_.data<T>();
    const T* dmask = decay_.data<T>();
    const T b1 = T(o.beta1), b2 = T(o.beta2), eps = T(o.eps);
    const T step_size = T(o.lr / bc1), sqrt_bc2 = T(std::sqrt(bc2)), lr_wd = T(o.lr * o.weight_decay);
    parallel_for(m_.numel(), kGrain, [&](int64_t s, int64_t e) {
      adamw_update(s, e, p, m, v, g, dmask, b1, b2, eps, step_size, sqrt_bc2, lr_wd);
    });
  });
}

SGD::SGD(nn::FlatParameters& params, SGDOptions options) : params_(params), options_(options) {
  if (options.momentum != 0) momentum_ = Tensor::zeros({params.size()}, params.values().dtype());
}

void SGD::step() {
  ++steps_;
  const SGDOptions o = options_;
  const bool first = steps_ == 1;
  ag::dispatch_float(params_.values().dtype(), [&]<class T>() {
    T* p = params_.values().data<T>();
    const T* g = params_.grads().data<T>();
    T* buf = momentum_.defined() ? momentum_.data<T>() : nullptr;
    const T lr = T(o.lr), mu = T(o.momentum), wd = T(o.weight_decay);
    parallel_for(params_.size(), kGrain, [&](int64_t s, int64_t e) {
      for (int64_t i = s; i < e; ++i) {
        T d = g[i] + wd * p[i];
        if (buf) {
          buf[i] = first ? d : mu * buf[i] + d;  // torch seeds the buffer with the first grad
          d = o.nesterov ? d + mu * buf[i] : buf[i];
        }
        p[i] -= lr * d;
      }
    });
  });
}

double cosine_with_warmup(int64_t step, double base_lr, int64_t warmup_steps, int64_t total_steps,
                          double min_lr) {
  if (step < warmup_steps) return base_lr * static_cast<double>(step) / warmup_steps;
  if (step >= total_steps) return min_lr;
  const double progress =
      static_cast<double>(step - warmup_steps) / static_cast<double>(total_steps - warmup_steps);
  return min_lr + 0.5 * (base_lr - min_lr) * (1.0 + std::cos(M_PI * progress));
}

double global_norm(const Tensor& values) {
  constexpr int64_t kBlock = 4096;
  const int64_t n = values.numel(), blocks = (n + kBlock - 1) / kBlock;
  std::vector<double> partial(static_cast<size_t>(blocks), 0.0);
  ag::dispatch_float(values.dtype(), [&]<class T>() {
    const T* x = values.data<T>();
    parallel_for(blocks, 8, [&](int64_t b0, int64_t b1) {
      for (int64_t b = b0; b < b1; ++b) {
        double s = 0;
        for (int64_t i = b * kBlock; i < std::min(n, (b + 1) * kBlock); ++i) s += double(x[i]) * x[i];
        partial[b] = s;
      }
    });
  });
  double total = 0;
  for (double s : partial) total += s;
  return std::sqrt(total);
}

double clip_grad_norm(Tensor& grads, double max_norm) {
  const double norm = global_norm(grads);
  const double coef = max_norm / (norm + 1e-6);
  if (coef < 1.0) {
    ag::dispatch_float(grads.dtype(), [&]<class T>() {
      T* g = grads.data<T>();
      const T c = T(coef);
      parallel_for(grads.numel(), kGrain, [&](int64_t s, int64_t e) {
        for (int64_t i = s; i < e; ++i) g[i] *= c;
      });
    });
  }
  return norm;
}

EMA::EMA(nn::FlatParameters& params, EMAOptions options)
    : params_(params), options_(options), shadow_(params.values().clone()) {}

double EMA::current_decay() const {
  if (!options_.warmup) return options_.decay;
  const double d = 1.0 - std::pow(1.0 + static_cast<double>(updates_), -options_.power);
  return std::max(0.0, std::min(options_.decay, d));
}

void EMA::update() {
  const double decay = current_decay();
  ++updates_;
  ag::dispatch_float(shadow_.dtype(), [&]<class T>() {
    T* s = shadow_.data<T>();
    const T* p = params_.values().data<T>();
    const T d = T(decay);
    parallel_for(shadow_.numel(), kGrain, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) s[i] = d * s[i] + (1 - d) * p[i];
    });
  });
}

void EMA::copy_to(nn::FlatParameters& params) const { params.values().copy_from(shadow_); }

}  // namespace histpol::optim
