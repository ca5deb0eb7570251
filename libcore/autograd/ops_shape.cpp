// Shape ops: views (reshape, squeeze, ...) share storage; permute, concat, slice and expand
// copy, because every kernel in this engine reads contiguous row-major memory.
#include <algorithm>
#include <cstring>
#include <numeric>

#include "libcore/autograd/axis.hpp"
#include "libcore/autograd/broadcast.hpp"
#include "libcore/autograd/ops.hpp"

namespace histpol::ag {
namespace {

using detail::Axis;
using detail::split_axis;

Shape contiguous_strides(const Shape& s) {
  Shape st(s.size(), 1);
  for (int64_t i = static_cast<int64_t>(s.size()) - 2; i >= 0; --i) st[i] = st[i + 1] * s[i + 1];
  return st;
}

// Copies a strided view of `src` (out shape `shape`, element strides `strides`) into a new
// contiguous tensor. Works on raw element sizes so it serves every dtype.
Tensor gather_strided(const Tensor& src, const Shape& shape, const Shape& strides,
                      int64_t base = 0) {
  Tensor out = Tensor::empty(shape, src.dtype());
  const Shape zero(shape.size(), 0);
  const size_t es = dtype_size(src.dtype());
  const char* ps = static_cast<const char*>(src.raw());
  char* po = static_cast<char*>(out.raw());
  if (shape.empty()) {
    std::memcpy(po, ps + base * es, es);
    return out;
  }
  // Typed copies for the common element sizes: a per-element memcpy of unknown size is slow.
  auto walk = [&]<class E>() {
    const E* s = reinterpret_cast<const E*>(ps) + base;
    E* d = reinterpret_cast<E*>(po);
    detail::for_each_broadcast(shape, strides, zero,
                               [&](int64_t o, int64_t i, int64_t) { d[o] = s[i]; });
  };
  if (es == 4) {
    walk.template operator()<uint32_t>();
  } else if (es == 8) {
    walk.template operator()<uint64_t>();
  } else {
    walk.template operator()<uint8_t>();
  }
  return out;
}

}  // namespace

Var reshape(const Var& a, Shape shape) {
  Tensor out = a.data().reshape(std::move(shape));
  return Var::make(out, {&a}, [sa = a.shape()](const Tensor& g, GradNode& n) {
    n.add_grad(0, g.reshape(sa));
  });
}

Var flatten(const Var& a, int64_t start_dim, int64_t end_dim) {
  if (a.ndim() == 0) return reshape(a, {1});
  start_dim = normalize_dim(start_dim, a.ndim());
  end_dim = normalize_dim(end_dim, a.ndim());
  Shape s(a.shape().begin(), a.shape().begin() + start_dim);
  int64_t m = 1;
  for (int64_t i = start_dim; i <= end_dim; ++i) m *= a.size(i);
  s.push_back(m);
  s.insert(s.end(), a.shape().begin() + end_dim + 1, a.shape().end());
  return reshape(a, s);
}

Var unsqueeze(const Var& a, int64_t dim) {
  dim = normalize_dim(dim, a.ndim() + 1);
  Shape s = a.shape();
  s.insert(s.begin() + dim, 1);
  return reshape(a, s);
}

Var squeeze(const Var& a, int64_t dim) {
  dim = normalize_dim(dim, a.ndim());
  if (a.size(dim) != 1) throw Error("squeeze: dimension " + std::to_string(dim) + " is not 1");
  Shape s = a.shape();
  s.erase(s.begin() + dim);
  return reshape(a, s);
}

Var permute(const Var& a, const Shape& order) {
  const int64_t nd = a.ndim();
  if (static_cast<int64_t>(order.size()) != nd) throw Error("permute: order has wrong length");
  Shape ord(nd), inverse(nd, -1);  // inline arrays: no heap in the closure
  for (int64_t i = 0; i < nd; ++i) {
    ord[i] = normalize_dim(order[i], nd);
    if (inverse[ord[i]] != -1) throw Error("permute: repeated dimension");
    inverse[ord[i]] = i;
  }
  const auto st = contiguous_strides(a.shape());
  Shape out_shape(nd);
  Shape strides(nd);
  for (int64_t i = 0; i < nd; ++i) out_shape[i] = a.size(ord[i]), strides[i] = st[ord[i]];
  Tensor out = gather_strided(a.data(), out_shape, strides);
  return Var::make(out, {&a}, [inverse](const Tensor& g, GradNode& n) {
    const auto gs = contiguous_strides(g.shape());
    Shape s(inverse.size());
    Shape strides(inverse.size());
    for (size_t i = 0; i < inverse.size(); ++i) {
      s[i] = g.shape()[inverse[i]];
      strides[i] = gs[inverse[i]];
    }
    n.add_grad(0, gather_strided(g, s, strides));
  });
}

Var transpose(const Var& a, int64_t dim0, int64_t dim1) {
  Shape order(static_cast<size_t>(a.ndim()));
  std::iota(order.begin(), order.end(), 0);
  std::swap(order[normalize_dim(dim0, a.ndim())], order[normalize_dim(dim1, a.ndim())]);
  return permute(a, order);
}

Var concat(const std::vector<Var>& parts, int64_t dim) {
  if (parts.empty()) throw Error("concat of no tensors");
  const Var& first = parts[0];
  dim = normalize_dim(dim, first.ndim());
  Shape out_shape = first.shape();
  out_shape[dim] = 0;
  std::vector<int64_t> sizes;
  for (const Var& p : parts) {
    Shape s = p.shape();
    if (p.ndim() != first.ndim() || p.dtype() != first.dtype()) {
      throw Error("concat: part " + shape_str(s) + " does not match " + shape_str(first.shape()));
    }
    s[dim] = 0;
    Shape f = first.shape();
    f[dim] = 0;
    if (s != f) throw Error("concat: part " + shape_str(p.shape()) + " mismatches off-axis");
    sizes.push_back(p.size(dim));
    out_shape[dim] += p.size(dim);
  }
  const Axis ax = split_axis(out_shape, dim);
  const size_t es = dtype_size(first.dtype());
  Tensor out = Tensor::empty(out_shape, first.dtype());
  char* po = static_cast<char*>(out.raw());
  int64_t at = 0;
  for (size_t p = 0; p < parts.size(); ++p) {
    const char* src = static_cast<const char*>(parts[p].data().raw());
    const int64_t w = sizes[p] * ax.inner;
    for (int64_t o = 0; o < ax.outer; ++o) {
      std::memcpy(po + (o * ax.n * ax.inner + at) * es, src + o * w * es, w * es);
    }
    at += w;
  }
  std::vector<Shape> shapes;
  for (const Var& p : parts) shapes.push_back(p.shape());
  return Var::make(out, parts, [sizes, shapes, ax, es](const Tensor& g, GradNode& n) {
    const char* pg = static_cast<const char*>(g.raw());
    int64_t at = 0;
    for (size_t p = 0; p < sizes.size(); ++p) {
      const int64_t w = sizes[p] * ax.inner;
      if (n.needs(p)) {
        Tensor gp = Tensor::empty(shapes[p], g.dtype());
        char* d = static_cast<char*>(gp.raw());
        for (int64_t o = 0; o < ax.outer; ++o) {
          std::memcpy(d + o * w * es, pg + (o * ax.n * ax.inner + at) * es, w * es);
        }
        n.add_grad(p, gp);
      }
      at += w;
    }
  });
}

Var stack(const std::vector<Var>& parts, int64_t dim) {
  if (parts.empty()) throw Error("stack of no tensors");
  dim = normalize_dim(dim, parts[0].ndim() + 1);
  std::vector<Var> expanded;
  expanded.reserve(parts.size());
  for (const Var& p : parts) expanded.push_back(unsqueeze(p, dim));
  return concat(expanded, dim);
}

Var slice(const Var& a, int64_t dim, int64_t start, int64_t end, int64_t step) {
  dim = normalize_dim(dim, a.ndim());
  const int64_t len = a.size(dim);
  if (step <= 0) throw Error("slice: step must be positive");
  if (start < 0) start += len;
  if (end < 0) end += len;
  start = std::clamp<int64_t>(start, 0, len);
  end = std::clamp<int64_t>(end, start, len);
  const int64_t count = (end - start + step - 1) / step;
  Shape out_shape = a.shape();
  out_shape[dim] = count;
  auto strides = contiguous_strides(a.shape());
  const int64_t base = start * strides[dim];
  strides[dim] *= step;
  Tensor out = gather_strided(a.data(), out_shape, strides, base);
  return Var::make(out, {&a}, [=, sa = a.shape()](const Tensor& g, GradNode& n) {
    // Scatter back with the same strided walk the forward used.
    Tensor gx = Tensor::zeros(sa, g.dtype());
    const Shape zero(out_shape.size(), 0);
    const size_t es = dtype_size(g.dtype());
    const char* pg = static_cast<const char*>(g.raw());
    char* px = static_cast<char*>(gx.raw());
    if (g.numel() > 0) {
      if (es == 4) {
        const auto* s = reinterpret_cast<const uint32_t*>(pg);
        auto* d = reinterpret_cast<uint32_t*>(px) + base;
        detail::for_each_broadcast(out_shape, strides, zero,
                                   [&](int64_t o, int64_t i, int64_t) { d[i] = s[o]; });
      } else {
        detail::for_each_broadcast(out_shape, strides, zero, [&](int64_t o, int64_t i, int64_t) {
          std::memcpy(px + (base + i) * es, pg + o * es, es);
        });
      }
    }
    n.add_grad(0, gx);
  });
}

Var expand(const Var& a, const Shape& shape) {
  if (detail::broadcast_shapes(a.shape(), shape) != shape) {
    throw Error("expand: " + shape_str(a.shape()) + " does not broadcast to " + shape_str(shape));
  }
  Tensor out = gather_strided(a.data(), shape, detail::broadcast_strides(a.shape(), shape));
  return Var::make(out, {&a}, [sa = a.shape()](const Tensor& g, GradNode& n) {
    n.add_grad(0, sum_to_shape(g, sa));
  });
}

}  // namespace histpol::ag
