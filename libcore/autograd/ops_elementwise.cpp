// Element-wise ops: broadcasting binary arithmetic and the unary activations. Each op's forward
// and its gradient formula sit together; only the operands a formula reads are captured.
#include <cmath>

#include "libcore/autograd/broadcast.hpp"
#include "libcore/autograd/ops.hpp"

namespace histpol::ag {
namespace detail {

Shape broadcast_shapes(const Shape& a, const Shape& b) {
  const size_t n = std::max(a.size(), b.size());
  Shape out(n);
  for (size_t i = 0; i < n; ++i) {
    const int64_t da = i < n - a.size() ? 1 : a[i - (n - a.size())];
    const int64_t db = i < n - b.size() ? 1 : b[i - (n - b.size())];
    if (da != db && da != 1 && db != 1) {
      throw Error("shapes " + shape_str(a) + " and " + shape_str(b) + " do not broadcast");
    }
    out[i] = da == 1 ? db : da;
  }
  return out;
}

Shape broadcast_strides(const Shape& in, const Shape& out) {
  Shape strides(out.size(), 0);
  int64_t s = 1;
  for (int64_t i = static_cast<int64_t>(in.size()) - 1; i >= 0; --i) {
    const size_t o = out.size() - in.size() + static_cast<size_t>(i);
    strides[o] = in[i] == 1 ? 0 : s;
    s *= in[i];
  }
  return strides;
}

}  // namespace detail

Tensor sum_to_shape(const Tensor& t, const Shape& shape) {
  if (t.shape() == shape) return t;
  Tensor out = Tensor::zeros(shape, t.dtype());
  const auto so = detail::broadcast_strides(shape, t.shape());
  dispatch_float(t.dtype(), [&]<class T>() {
    const T* src = t.data<T>();
    T* dst = out.data<T>();
    // Serial: several source elements land on one destination element.
    const int64_t nd = t.ndim();
    const int64_t inner = nd ? t.shape()[nd - 1] : 1;
    const int64_t rows = inner ? t.numel() / inner : 0;
    const int64_t io = nd ? so[nd - 1] : 0;
    for (int64_t r = 0; r < rows; ++r) {
      int64_t oo = 0, rem = r;
      for (int64_t d = nd - 2; d >= 0; --d) {
        oo += (rem % t.shape()[d]) * so[d];
        rem /= t.shape()[d];
      }
      const T* s = src + r * inner;
      for (int64_t j = 0; j < inner; ++j) dst[oo + j * io] += s[j];
    }
  });
  return out;
}

namespace {

void check_same_dtype(const Var& a, const Var& b, const char* op) {
  if (a.dtype() != b.dtype()) {
    throw Error(std::string(op) + ": dtypes " + std::string(dtype_name(a.dtype())) + " and " +
                std::string(dtype_name(b.dtype())) + " differ");
  }
}

// out = f(a, b) with broadcasting; a straight loop when the shapes already agree.
template <class T, class F>
Tensor binary_forward(const Tensor& a, const Tensor& b, F f) {
  const Shape out_shape = detail::broadcast_shapes(a.shape(), b.shape());
  Tensor out = Tensor::empty(out_shape, a.dtype());
  const T* pa = a.data<T>();
  const T* pb = b.data<T>();
  T* po = out.data<T>();
  if (a.shape() == b.shape()) {
    parallel_for(out.numel(), kElementwiseGrain, [&](int64_t s, int64_t e) {
      for (int64_t i = s; i < e; ++i) po[i] = f(pa[i], pb[i]);
    });
  } else {
    const auto sa = detail::broadcast_strides(a.shape(), out_shape);
    const auto sb = detail::broadcast_strides(b.shape(), out_shape);
    detail::for_each_broadcast(out_shape, sa, sb,
                               [&](int64_t o, int64_t ia, int64_t ib) { po[o] = f(pa[ia], pb[ib]); });
  }
  return out;
}

// The gradient of a broadcast operand: g * d(out)/d(operand), summed back to its shape.
template <class T, class F>
Tensor binary_grad(const Tensor& g, const Tensor& a, const Tensor& b, const Shape& target, F df) {
  Tensor full = Tensor::empty(g.shape(), g.dtype());
  T* pf = full.data<T>();
  const T* pg = g.data<T>();
  const T* pa = a.data<T>();
  const T* pb = b.data<T>();
  const auto sa = detail::broadcast_strides(a.shape(), g.shape());
  const auto sb = detail::broadcast_strides(b.shape(), g.shape());
  detail::for_each_broadcast(g.shape(), sa, sb, [&](int64_t o, int64_t ia, int64_t ib) {
    pf[o] = pg[o] * df(pa[ia], pb[ib]);
  });
  return sum_to_shape(full, target);
}

}  // namespace

Var add(const Var& a, const Var& b) {
  check_same_dtype(a, b, "add");
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = binary_forward<T>(a.data(), b.data(), [](T x, T y) { return x + y; });
    return Var::make(out, {&a, &b},
                     [sa = a.shape(), sb = b.shape()](const Tensor& g, GradNode& n) {
                       if (n.needs(0)) n.add_grad(0, sum_to_shape(g, sa));
                       if (n.needs(1)) n.add_grad(1, sum_to_shape(g, sb));
                     });
  });
}

Var sub(const Var& a, const Var& b) {
  check_same_dtype(a, b, "sub");
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = binary_forward<T>(a.data(), b.data(), [](T x, T y) { return x - y; });
    return Var::make(out, {&a, &b},
                     [sa = a.shape(), sb = b.shape()](const Tensor& g, GradNode& n) {
                       if (n.needs(0)) n.add_grad(0, sum_to_shape(g, sa));
                       if (n.needs(1)) {
                         Tensor gb = sum_to_shape(g, sb).clone();
                         T* p = gb.data<T>();
                         for (int64_t i = 0; i < gb.numel(); ++i) p[i] = -p[i];
                         n.add_grad(1, gb);
                       }
                     });
  });
}

Var mul(const Var& a, const Var& b) {
  check_same_dtype(a, b, "mul");
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = binary_forward<T>(a.data(), b.data(), [](T x, T y) { return x * y; });
    // a's data is needed only for b's gradient and vice versa.
    Tensor keep_a = b.requires_grad() ? a.data() : Tensor();
    Tensor keep_b = a.requires_grad() ? b.data() : Tensor();
    return Var::make(out, {&a, &b},
                     [keep_a, keep_b, sa = a.shape(), sb = b.shape()](const Tensor& g,
                                                                       GradNode& n) {
                       if (n.needs(0)) {
                         n.add_grad(0, binary_grad<T>(g, keep_b, keep_b, sa,
                                                      [](T y, T) { return y; }));
                       }
                       if (n.needs(1)) {
                         n.add_grad(1, binary_grad<T>(g, keep_a, keep_a, sb,
                                                      [](T x, T) { return x; }));
                       }
                     });
  });
}

Var div(const Var& a, const Var& b) {
  check_same_dtype(a, b, "div");
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = binary_forward<T>(a.data(), b.data(), [](T x, T y) { return x / y; });
    Tensor keep_a = b.requires_grad() ? a.data() : Tensor();
    Tensor keep_b = b.data();
    return Var::make(out, {&a, &b},
                     [keep_a, keep_b, sa = a.shape(), sb = b.shape()](const Tensor& g,
                                                                       GradNode& n) {
                       if (n.needs(0)) {
                         n.add_grad(0, binary_grad<T>(g, keep_b, keep_b, sa,
                                                      [](T y, T) { return T(1) / y; }));
                       }
                       if (n.needs(1)) {
                         n.add_grad(1, binary_grad<T>(g, keep_a, keep_b, sb,
                                                      [](T x, T y) { return -x / (y * y); }));
                       }
                     });
  });
}

namespace {

// A unary op y = f(x) with dy/dx = df(x, y). Only the side(s) df reads are kept alive.
template <class Fwd, class Bwd>
Var unary(const Var& a, bool keep_x, bool keep_y, Fwd f, Bwd df) {
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty(a.shape(), a.dtype());
    const T* px = a.data().data<T>();
    T* py = out.data<T>();
    parallel_for(out.numel(), kElementwiseGrain, [&](int64_t s, int64_t e) {
      for (int64_t i = s; i < e; ++i) py[i] = f(px[i]);
    });
    Tensor x = keep_x ? a.data() : Tensor();
    Tensor y = keep_y ? out : Tensor();
    return Var::make(out, {&a}, [x, y, df](const Tensor& g, GradNode& n) {
      Tensor gx = Tensor::empty(g.shape(), g.dtype());
      const T* pg = g.data<T>();
      const T* xs = x.defined() ? x.data<T>() : nullptr;
      const T* ys = y.defined() ? y.data<T>() : nullptr;
      T* po = gx.data<T>();
      parallel_for(gx.numel(), kElementwiseGrain, [&](int64_t s, int64_t e) {
        for (int64_t i = s; i < e; ++i) po[i] = pg[i] * df(xs ? xs[i] : T(0), ys ? ys[i] : T(0));
      });
      n.add_grad(0, gx);
    });
  });
}

template <class T> T gelu_exact(T x) { return T(0.5) * x * (T(1) + std::erf(x * T(M_SQRT1_2))); }
template <class T> T softplus(T x) { return x > T(20) ? x : std::log1p(std::exp(x)); }
template <class T> T sigmoid_of(T x) { return T(1) / (T(1) + std::exp(-x)); }

}  // namespace

Var add_scalar(const Var& a, double s) {
  return unary(a, false, false, [s](auto x) { return x + static_cast<decltype(x)>(s); },
               [](auto x, auto) { return decltype(x)(1); });
}
Var mul_scalar(const Var& a, double s) {
  return unary(a, false, false, [s](auto x) { return x * static_cast<decltype(x)>(s); },
               [s](auto x, auto) { return static_cast<decltype(x)>(s); });
}
Var pow_scalar(const Var& a, double p) {
  return unary(a, true, false, [p](auto x) { return std::pow(x, static_cast<decltype(x)>(p)); },
               [p](auto x, auto) {
                 using T = decltype(x);
                 return static_cast<T>(p) * std::pow(x, static_cast<T>(p - 1));
               });
}
Var neg(const Var& a) { return mul_scalar(a, -1.0); }
Var exp(const Var& a) {
  return unary(a, false, true, [](auto x) { return std::exp(x); }, [](auto, auto y) { return y; });
}
Var log(const Var& a) {
  return unary(a, true, false, [](auto x) { return std::log(x); },
               [](auto x, auto) { return 1 / x; });
}
Var sqrt(const Var& a) {
  return unary(a, false, true, [](auto x) { return std::sqrt(x); },
               [](auto, auto y) { return static_cast<decltype(y)>(0.5) / y; });
}
Var abs(const Var& a) {
  return unary(a, true, false, [](auto x) { return std::abs(x); },
               [](auto x, auto) { return static_cast<decltype(x)>((x > 0) - (x < 0)); });
}
Var tanh(const Var& a) {
  return unary(a, false, true, [](auto x) { return std::tanh(x); },
               [](auto, auto y) { return 1 - y * y; });
}
Var sigmoid(const Var& a) {
  return unary(a, false, true, [](auto x) { return sigmoid_of(x); },
               [](auto, auto y) { return y * (1 - y); });
}
Var relu(const Var& a) {
  return unary(a, false, true, [](auto x) { return x > 0 ? x : decltype(x)(0); },
               [](auto, auto y) { return static_cast<decltype(y)>(y > 0); });
}
Var gelu(const Var& a, bool approximate) {
  if (approximate) {
    return unary(
        a, true, false,
        [](auto x) {
          using T = decltype(x);
          const T c = T(0.7978845608028654);  // sqrt(2/pi)
          return T(0.5) * x * (1 + std::tanh(c * (x + T(0.044715) * x * x * x)));
        },
        [](auto x, auto) {
          using T = decltype(x);
          const T c = T(0.7978845608028654);
          const T t = std::tanh(c * (x + T(0.044715) * x * x * x));
          return T(0.5) * (1 + t) + T(0.5) * x * (1 - t * t) * c * (1 + T(3 * 0.044715) * x * x);
        });
  }
  return unary(a, true, false, [](auto x) { return gelu_exact(x); },
               [](auto x, auto) {
                 using T = decltype(x);
                 const T cdf = T(0.5) * (1 + std::erf(x * T(M_SQRT1_2)));
                 const T pdf = std::exp(T(-0.5) * x * x) * T(0.3989422804014327);
                 return cdf + x * pdf;
               });
}
Var silu(const Var& a) {
  return unary(a, true, false, [](auto x) { return x * sigmoid_of(x); },
               [](auto x, auto) {
                 const auto s = sigmoid_of(x);
                 return s * (1 + x * (1 - s));
               });
}
namespace {

// tanh(softplus(x)) from one exp: with e = exp(x), tanh(log(1 + e)) = ((1 + e)^2 - 1) / ((1 + e)^2 + 1)
// = n / (n + 2), n = e (e + 2). Above x = 20 it is 1 to working precision (and e^2 would
// overflow float near x = 44); below, n is never a difference of near-equal terms.
template <class T> T tanh_softplus(T x, T e) { return x > T(20) ? T(1) : e * (e + T(2)) / (e * (e + T(2)) + T(2)); }

}  // namespace

Var mish(const Var& a) {
  // x tanh(softplus(x)); the derivative t + x (1 - t^2) sigmoid(x) reuses the same exp. One
  // transcendental instead of exp, log1p and tanh: Mish is a tenth of a diffusion U-Net step.
  return unary(a, true, false, [](auto x) { return x * tanh_softplus(x, std::exp(x)); },
               [](auto x, auto) {
                 using T = decltype(x);
                 const T e = std::exp(x), t = tanh_softplus(x, e);
                 const T sigmoid = x > T(20) ? T(1) : e / (T(1) + e);
                 return t + x * (T(1) - t * t) * sigmoid;
               });
}

}  // namespace histpol::ag
