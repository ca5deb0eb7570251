// Indexing ops: gather, index_select and masked_fill. Backward passes scatter-add serially,
// because repeated indices send several gradients to one element.
#include "libcore/autograd/broadcast.hpp"
#include "libcore/autograd/ops.hpp"

namespace histpol::ag {
namespace {

void check_index_tensor(const Tensor& index, const char* op) {
  if (!index.defined() || index.dtype() != DType::kI64) {
    throw Error(std::string(op) + ": index must be an int64 tensor");
  }
}

int64_t checked_index(int64_t i, int64_t size, const char* op) {
  if (i < 0 || i >= size) {
    throw Error(std::string(op) + ": index " + std::to_string(i) + " out of range [0, " +
                std::to_string(size) + ")");
  }
  return i;
}

// For every element of `index` (walking its shape), the flat offset into a tensor of shape
// `src` whose coordinate on `dim` is replaced by the index value.
std::vector<int64_t> gather_offsets(const Shape& src, const Tensor& index, int64_t dim) {
  const Shape& is = index.shape();
  const int64_t nd = static_cast<int64_t>(is.size());
  std::vector<int64_t> src_strides(nd, 1);
  for (int64_t d = nd - 2; d >= 0; --d) src_strides[d] = src_strides[d + 1] * src[d + 1];
  std::vector<int64_t> offsets(static_cast<size_t>(index.numel()));
  const int64_t* pi = index.data<int64_t>();
  for (int64_t e = 0; e < index.numel(); ++e) {
    int64_t rem = e, off = 0;
    for (int64_t d = nd - 1; d >= 0; --d) {
      const int64_t c = rem % is[d];
      rem /= is[d];
      off += (d == dim ? checked_index(pi[e], src[d], "gather") : c) * src_strides[d];
    }
    offsets[static_cast<size_t>(e)] = off;
  }
  return offsets;
}

}  // namespace

Var gather(const Var& a, int64_t dim, const Tensor& index) {
  check_index_tensor(index, "gather");
  dim = normalize_dim(dim, a.ndim());
  if (index.ndim() != a.ndim()) throw Error("gather: index must have the input's rank");
  for (int64_t d = 0; d < a.ndim(); ++d) {
    if (d != dim && index.size(d) > a.size(d)) {
      throw Error("gather: index " + shape_str(index.shape()) + " larger than input " +
                  shape_str(a.shape()) + " off the gather axis");
    }
  }
  const auto offsets = gather_offsets(a.shape(), index, dim);
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty(index.shape(), a.dtype());
    const T* pa = a.data().data<T>();
    T* po = out.data<T>();
    for (size_t e = 0; e < offsets.size(); ++e) po[e] = pa[offsets[e]];
    return Var::make(out, {&a}, [offsets, sa = a.shape()](const Tensor& g, GradNode& n) {
      Tensor gx = Tensor::zeros(sa, g.dtype());
      const T* pg = g.data<T>();
      T* px = gx.data<T>();
      for (size_t e = 0; e < offsets.size(); ++e) px[offsets[e]] += pg[e];
      n.add_grad(0, gx);
    });
  });
}

Var index_select(const Var& a, int64_t dim, const Tensor& index) {
  check_index_tensor(index, "index_select");
  if (index.ndim() != 1) throw Error("index_select: index must be 1-d");
  dim = normalize_dim(dim, a.ndim());
  int64_t outer = 1, inner = 1;
  for (int64_t d = 0; d < dim; ++d) outer *= a.size(d);
  for (int64_t d = dim + 1; d < a.ndim(); ++d) inner *= a.size(d);
  const int64_t n_in = a.size(dim), n_out = index.numel();
  std::vector<int64_t> idx(index.data<int64_t>(), index.data<int64_t>() + n_out);
  for (int64_t& i : idx) checked_index(i, n_in, "index_select");
  Shape out_shape = a.shape();
  out_shape[dim] = n_out;
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty(out_shape, a.dtype());
    const T* pa = a.data().data<T>();
    T* po = out.data<T>();
    for (int64_t o = 0; o < outer; ++o) {
      for (int64_t j = 0; j < n_out; ++j) {
        std::copy_n(pa + (o * n_in + idx[j]) * inner, inner, po + (o * n_out + j) * inner);
      }
    }
    return Var::make(out, {&a}, [=, sa = a.shape()](const Tensor& g, GradNode& n) {
      Tensor gx = Tensor::zeros(sa, g.dtype());
      const T* pg = g.data<T>();
      T* px = gx.data<T>();
      for (int64_t o = 0; o < outer; ++o) {
        for (int64_t j = 0; j < n_out; ++j) {
          T* dst = px + (o * n_in + idx[j]) * inner;
          const T* src = pg + (o * n_out + j) * inner;
          for (int64_t k = 0; k < inner; ++k) dst[k] += src[k];
        }
      }
      n.add_grad(0, gx);
    });
  });
}

Var masked_fill(const Var& a, const Tensor& mask, double value) {
  if (!mask.defined() || mask.dtype() != DType::kU8) throw Error("masked_fill: mask must be uint8");
  if (detail::broadcast_shapes(a.shape(), mask.shape()) != a.shape()) {
    throw Error("masked_fill: mask " + shape_str(mask.shape()) + " does not broadcast to " +
                shape_str(a.shape()));
  }
  // Expand the mask once; forward and backward then share it.
  Tensor full_mask = Tensor::empty(a.shape(), DType::kU8);
  {
    const uint8_t* pm = mask.data<uint8_t>();
    uint8_t* pf = full_mask.data<uint8_t>();
    const Shape zero(a.shape().size(), 0);
    if (a.ndim() == 0) {
      pf[0] = pm[0];
    } else {
      detail::for_each_broadcast(a.shape(), detail::broadcast_strides(mask.shape(), a.shape()),
                                 zero, [&](int64_t o, int64_t i, int64_t) { pf[o] = pm[i]; });
    }
  }
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = a.data().clone();
    T* po = out.data<T>();
    const uint8_t* pf = full_mask.data<uint8_t>();
    for (int64_t i = 0; i < out.numel(); ++i) {
      if (pf[i]) po[i] = static_cast<T>(value);
    }
    return Var::make(out, {&a}, [full_mask](const Tensor& g, GradNode& n) {
      Tensor gx = g.clone();
      T* px = gx.data<T>();
      const uint8_t* pf = full_mask.data<uint8_t>();
      for (int64_t i = 0; i < gx.numel(); ++i) {
        if (pf[i]) px[i] = 0;
      }
      n.add_grad(0, gx);
    });
  });
}

}  // namespace histpol::ag
