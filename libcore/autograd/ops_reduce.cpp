// Reductions (sum, mean, max) and softmax / log-softmax along one dimension. A dimension op views
// its input as [outer, n, inner] so one loop nest serves every axis.
#include <algorithm>
#include <cmath>
#include <limits>

#include "libcore/autograd/axis.hpp"
#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"

namespace histpol::ag {
namespace {

using detail::Axis;
using detail::split_axis;

Shape reduced_shape(const Shape& s, int64_t dim, bool keepdim) {
  Shape out = s;
  if (keepdim) {
    out[dim] = 1;
  } else {
    out.erase(out.begin() + dim);
  }
  return out;
}

}  // namespace

Var sum(const Var& a) {
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty({}, a.dtype());
    const T* p = a.data().data<T>();
    // Serial on purpose: a fixed summation order keeps losses bit-identical across threads.
    double acc = 0;
    for (int64_t i = 0; i < a.numel(); ++i) acc += p[i];
    out.data<T>()[0] = static_cast<T>(acc);
    return Var::make(out, {&a}, [shape = a.shape()](const Tensor& g, GradNode& n) {
      n.add_grad(0, Tensor::full(shape, g.item(), g.dtype()));
    });
  });
}

Var mean(const Var& a) {
  if (a.numel() == 0) throw Error("mean of an empty tensor");
  return mul_scalar(sum(a), 1.0 / static_cast<double>(a.numel()));
}

Var sum(const Var& a, int64_t dim, bool keepdim) {
  dim = normalize_dim(dim, a.ndim());
  const Axis ax = split_axis(a.shape(), dim);
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = Tensor::zeros(reduced_shape(a.shape(), dim, keepdim), a.dtype());
    const T* p = a.data().data<T>();
    T* o = out.data<T>();
    parallel_for(ax.outer, std::max<int64_t>(1, kElementwiseGrain / (ax.n * ax.inner + 1)),
                 [&](int64_t b, int64_t e) {
                   for (int64_t i = b; i < e; ++i) {
                     for (int64_t j = 0; j < ax.n; ++j) {
                       const T* row = p + (i * ax.n + j) * ax.inner;
                       T* dst = o + i * ax.inner;
                       for (int64_t k = 0; k < ax.inner; ++k) dst[k] += row[k];
                     }
                   }
                 });
    return Var::make(out, {&a}, [ax, shape = a.shape()](const Tensor& g, GradNode& n) {
      Tensor gx = Tensor::empty(shape, g.dtype());
      const T* pg = g.data<T>();
      T* px = gx.data<T>();
      parallel_for(ax.outer, std::max<int64_t>(1, kElementwiseGrain / (ax.n * ax.inner + 1)),
                   [&](int64_t b, int64_t e) {
                     for (int64_t i = b; i < e; ++i) {
                       for (int64_t j = 0; j < ax.n; ++j) {
                         std::copy_n(pg + i * ax.inner, ax.inner, px + (i * ax.n + j) * ax.inner);
                       }
                     }
                   });
      n.add_grad(0, gx);
    });
  });
}

Var mean(const Var& a, int64_t dim, bool keepdim) {
  const int64_t n = a.size(dim);
  if (n == 0) throw Error("mean over an empty dimension");
  return mul_scalar(sum(a, dim, keepdim), 1.0 / static_cast<double>(n));
}

Var max(const Var& a, int64_t dim, bool keepdim) {
  dim = normalize_dim(dim, a.ndim());
  const Axis ax = split_axis(a.shape(), dim);
  if (ax.n == 0) throw Error("max over an empty dimension");
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty(reduced_shape(a.shape(), dim, keepdim), a.dtype());
    Tensor arg = Tensor::empty({ax.outer * ax.inner}, DType::kI64);
    const T* p = a.data().data<T>();
    T* o = out.data<T>();
    int64_t* am = arg.data<int64_t>();
    for (int64_t i = 0; i < ax.outer; ++i) {
      for (int64_t k = 0; k < ax.inner; ++k) {
        int64_t best = 0;
        T bv = p[i * ax.n * ax.inner + k];
        for (int64_t j = 1; j < ax.n; ++j) {
          const T v = p[(i * ax.n + j) * ax.inner + k];
          if (v > bv) bv = v, best = j;
        }
        o[i * ax.inner + k] = bv;
        am[i * ax.inner + k] = best;
      }
    }
    return Var::make(out, {&a}, [ax, arg, shape = a.shape()](const Tensor& g, GradNode& n) {
      Tensor gx = Tensor::zeros(shape, g.dtype());
      const T* pg = g.data<T>();
      const int64_t* am = arg.data<int64_t>();
      T* px = gx.data<T>();
      for (int64_t i = 0; i < ax.outer; ++i) {
        for (int64_t k = 0; k < ax.inner; ++k) {
          px[(i * ax.n + am[i * ax.inner + k]) * ax.inner + k] = pg[i * ax.inner + k];
        }
      }
      n.add_grad(0, gx);
    });
  });
}

Var segment_max(const Var& a, const std::vector<int64_t>& offsets, double empty_value) {
  if (a.ndim() != 2) throw Error("segment_max: input must be [Q, d], got " + shape_str(a.shape()));
  if (offsets.empty() || offsets.front() < 0 || offsets.back() > a.size(0) || !std::is_sorted(offsets.begin(), offsets.end()))
    throw Error("segment_max: offsets must ascend from >= 0 to <= " + std::to_string(a.size(0)));
  const int64_t S = static_cast<int64_t>(offsets.size()) - 1, d = a.size(1);
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty({S, d}, a.dtype());
    Tensor arg = Tensor::empty({S * d}, DType::kI64);  // the winning row, -1 for an empty segment
    const T* p = a.data().data<T>();
    T* o = out.data<T>();
    int64_t* am = arg.data<int64_t>();
    parallel_for(S, std::max<int64_t>(1, kElementwiseGrain / (d * 8 + 1)), [&](int64_t b, int64_t e) {
      for (int64_t s = b; s < e; ++s) {
        const int64_t begin = offsets[static_cast<size_t>(s)], end = offsets[static_cast<size_t>(s) + 1];
        T* os = o + s * d;
        int64_t* as = am + s * d;
        if (begin == end) {
          std::fill(os, os + d, static_cast<T>(empty_value));
          std::fill(as, as + d, int64_t{-1});
          continue;
        }
        std::copy_n(p + begin * d, d, os);
        std::fill(as, as + d, begin);
        for (int64_t r = begin + 1; r < end; ++r) {  // row-major: each row is one contiguous pass
          const T* pr = p + r * d;
          for (int64_t k = 0; k < d; ++k)
            if (pr[k] > os[k]) os[k] = pr[k], as[k] = r;
        }
      }
    });
    return Var::make(out, {&a}, [arg, shape = a.shape(), d](const Tensor& g, GradNode& n) {
      Tensor gx = Tensor::zeros(shape, g.dtype());
      const T* pg = g.data<T>();
      const int64_t* am = arg.data<int64_t>();
      T* px = gx.data<T>();
      const int64_t cells = arg.numel();
      for (int64_t i = 0; i < cells; ++i)
        if (am[i] >= 0) px[am[i] * d + i % d] += pg[i];
      n.add_grad(0, gx);
    });
  });
}

namespace {

// Shared body of softmax and log_softmax; `log_space` selects the output and gradient formula.
Var softmax_impl(const Var& a, int64_t dim, bool log_space) {
  dim = normalize_dim(dim, a.ndim());
  const Axis ax = split_axis(a.shape(), dim);
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty(a.shape(), a.dtype());
    const T* p = a.data().data<T>();
    T* o = out.data<T>();
    const int64_t lanes = ax.outer * ax.inner;
    parallel_for(lanes, std::max<int64_t>(1, kElementwiseGrain / (ax.n + 1)),
                 [&](int64_t b, int64_t e) {
                   for (int64_t l = b; l < e; ++l) {
                     const int64_t i = l / ax.inner, k = l % ax.inner;
                     const T* x = p + i * ax.n * ax.inner + k;
                     T* y = o + i * ax.n * ax.inner + k;
                     T m = -std::numeric_limits<T>::infinity();
                     for (int64_t j = 0; j < ax.n; ++j) m = std::max(m, x[j * ax.inner]);
                     T s = 0;
                     for (int64_t j = 0; j < ax.n; ++j) s += std::exp(x[j * ax.inner] - m);
                     const T ls = std::log(s);
                     for (int64_t j = 0; j < ax.n; ++j) {
                       const T z = x[j * ax.inner] - m - ls;
                       y[j * ax.inner] = log_space ? z : std::exp(z);
                     }
                   }
                 });
    return Var::make(out, {&a}, [ax, out, log_space](const Tensor& g, GradNode& n) {
      Tensor gx = Tensor::empty(g.shape(), g.dtype());
      const T* pg = g.data<T>();
      const T* py = out.data<T>();
      T* px = gx.data<T>();
      const int64_t lanes = ax.outer * ax.inner;
      parallel_for(lanes, std::max<int64_t>(1, kElementwiseGrain / (ax.n + 1)),
                   [&](int64_t b, int64_t e) {
                     for (int64_t l = b; l < e; ++l) {
                       const int64_t off = (l / ax.inner) * ax.n * ax.inner + l % ax.inner;
                       T s = 0;
                       for (int64_t j = 0; j < ax.n; ++j) {
                         const int64_t q = off + j * ax.inner;
                         s += log_space ? pg[q] : pg[q] * py[q];
                       }
                       for (int64_t j = 0; j < ax.n; ++j) {
                         const int64_t q = off + j * ax.inner;
                         // log-softmax: g - softmax * sum(g); softmax: y * (g - sum(g * y)).
                         px[q] = log_space ? pg[q] - std::exp(py[q]) * s : py[q] * (pg[q] - s);
                       }
                     }
                   });
      n.add_grad(0, gx);
    });
  });
}

}  // namespace

Var softmax(const Var& a, int64_t dim) { return softmax_impl(a, dim, false); }
Var log_softmax(const Var& a, int64_t dim) { return softmax_impl(a, dim, true); }

}  // namespace histpol::ag
