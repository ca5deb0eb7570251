// Losses, mean-reduced as torch's defaults. Each is one fused node: the per-element derivative
// is written in the same pass that the backward scales by the incoming scalar gradient.
#include <cmath>
#include <limits>

#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"

namespace histpol::ag {
namespace {

// loss = mean(f(pred - target)); f' gives d(loss)/d(pred) up to the 1/N factor.
template <class F, class DF>
Var pointwise_loss(const Var& pred, const Var& target, const char* name, F f, DF df) {
  if (pred.shape() != target.shape() || pred.dtype() != target.dtype()) {
    throw Error(std::string(name) + ": prediction " + shape_str(pred.shape()) +
                " and target " + shape_str(target.shape()) + " differ");
  }
  if (pred.numel() == 0) throw Error(std::string(name) + " of empty tensors");
  return dispatch_float(pred.dtype(), [&]<class T>() {
    const T* pp = pred.data().data<T>();
    const T* pt = target.data().data<T>();
    const int64_t n = pred.numel();
    double acc = 0;  // serial: a fixed order keeps the loss bit-identical
    for (int64_t i = 0; i < n; ++i) acc += f(static_cast<double>(pp[i]) - pt[i]);
    Tensor out = Tensor::full({}, acc / static_cast<double>(n), pred.dtype());
    return Var::make(out, {&pred, &target},
                     [=, pd = pred.data(), td = target.data()](const Tensor& g, GradNode& node) {
                       const T scale = static_cast<T>(g.item() / static_cast<double>(n));
                       Tensor gp = Tensor::empty(pd.shape(), g.dtype());
                       const T* pp = pd.data<T>();
                       const T* pt = td.data<T>();
                       T* pgp = gp.data<T>();
                       for (int64_t i = 0; i < n; ++i) pgp[i] = scale * df(pp[i] - pt[i]);
                       if (node.needs(1)) {
                         Tensor gt = Tensor::empty(pd.shape(), g.dtype());
                         T* pgt = gt.data<T>();
                         for (int64_t i = 0; i < n; ++i) pgt[i] = -pgp[i];
                         node.add_grad(1, gt);
                       }
                       node.add_grad(0, gp);
                     });
  });
}

}  // namespace

Var mse_loss(const Var& pred, const Var& target) {
  return pointwise_loss(pred, target, "mse_loss", [](double d) { return d * d; },
                        [](auto d) { return 2 * d; });
}

Var l1_loss(const Var& pred, const Var& target) {
  return pointwise_loss(pred, target, "l1_loss", [](double d) { return std::abs(d); },
                        [](auto d) { return static_cast<decltype(d)>((d > 0) - (d < 0)); });
}

Var smooth_l1_loss(const Var& pred, const Var& target, double beta) {
  if (beta <= 0) throw Error("smooth_l1_loss: beta must be positive");
  return pointwise_loss(
      pred, target, "smooth_l1_loss",
      [beta](double d) { return std::abs(d) < beta ? 0.5 * d * d / beta : std::abs(d) - 0.5 * beta; },
      [beta](auto d) {
        using T = decltype(d);
        return std::abs(d) < static_cast<T>(beta) ? d / static_cast<T>(beta)
                                                  : static_cast<T>((d > 0) - (d < 0));
      });
}

Var cross_entropy(const Var& logits, const Tensor& target, int64_t ignore_index) {
  if (logits.ndim() != 2) throw Error("cross_entropy: logits must be [N, C]");
  const int64_t N = logits.size(0), C = logits.size(1);
  if (!target.defined() || target.dtype() != DType::kI64 || target.shape() != Shape{N}) {
    throw Error("cross_entropy: target must be int64 [" + std::to_string(N) + "]");
  }
  const int64_t* pt = target.data<int64_t>();
  int64_t count = 0;
  for (int64_t i = 0; i < N; ++i) {
    if (pt[i] == ignore_index) continue;
    if (pt[i] < 0 || pt[i] >= C) {
      throw Error("cross_entropy: class " + std::to_string(pt[i]) + " out of range [0, " +
                  std::to_string(C) + ")");
    }
    ++count;
  }
  return dispatch_float(logits.dtype(), [&]<class T>() {
    // Softmax probabilities are the saved state: the gradient is (p - onehot) / count.
    Tensor probs = Tensor::empty({N, C}, logits.dtype());
    const T* pl = logits.data().data<T>();
    T* pp = probs.data<T>();
    std::vector<double> row_loss(static_cast<size_t>(N), 0.0);
    parallel_for(N, std::max<int64_t>(1, kElementwiseGrain / (C + 1)), [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) {
        const T* x = pl + i * C;
        T m = -std::numeric_limits<T>::infinity();
        for (int64_t c = 0; c < C; ++c) m = std::max(m, x[c]);
        T s = 0;
        for (int64_t c = 0; c < C; ++c) s += (pp[i * C + c] = std::exp(x[c] - m));
        for (int64_t c = 0; c < C; ++c) pp[i * C + c] /= s;
        if (pt[i] != ignore_index) row_loss[i] = std::log(s) + m - x[pt[i]];
      }
    });
    double total = 0;
    for (double l : row_loss) total += l;
    const double loss = count ? total / static_cast<double>(count) : 0.0;
    Tensor out = Tensor::full({}, loss, logits.dtype());
    return Var::make(out, {&logits}, [=](const Tensor& g, GradNode& n) {
      Tensor gx = Tensor::empty({N, C}, g.dtype());
      const T scale = count ? static_cast<T>(g.item() / static_cast<double>(count)) : T(0);
      const T* pp = probs.data<T>();
      const int64_t* pt = target.data<int64_t>();
      T* pg = gx.data<T>();
      for (int64_t i = 0; i < N; ++i) {
        const bool ignored = pt[i] == ignore_index;
        for (int64_t c = 0; c < C; ++c) {
          pg[i * C + c] = ignored ? T(0) : scale * (pp[i * C + c] - (c == pt[i] ? T(1) : T(0)));
        }
      }
      n.add_grad(0, gx);
    });
  });
}

}  // namespace histpol::ag
