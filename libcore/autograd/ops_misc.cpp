// Embedding lookup and seeded dropout.
#include <atomic>

#include "libcore/autograd/dropout_mask.hpp"
#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"

namespace histpol::ag {
namespace {

std::atomic<uint64_t> g_seed_state{0x9E3779B97F4A7C15ull};

using detail::mix64;

}  // namespace

void manual_seed(uint64_t seed) { g_seed_state.store(mix64(seed)); }
uint64_t next_seed() { return mix64(g_seed_state.fetch_add(1)); }

Var embedding(const Var& weight, const Tensor& indices) {
  if (weight.ndim() != 2) throw Error("embedding: weight must be [num_embeddings, dim]");
  if (!indices.defined() || indices.dtype() != DType::kI64) {
    throw Error("embedding: indices must be an int64 tensor");
  }
  const int64_t V = weight.size(0), D = weight.size(1), n = indices.numel();
  const int64_t* pi = indices.data<int64_t>();
  for (int64_t i = 0; i < n; ++i) {
    if (pi[i] < 0 || pi[i] >= V) {
      throw Error("embedding: index " + std::to_string(pi[i]) + " out of range [0, " +
                  std::to_string(V) + ")");
    }
  }
  Shape out_shape = indices.shape();
  out_shape.push_back(D);
  return dispatch_float(weight.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty(out_shape, weight.dtype());
    const T* pw = weight.data().data<T>();
    T* po = out.data<T>();
    for (int64_t i = 0; i < n; ++i) std::copy_n(pw + pi[i] * D, D, po + i * D);
    return Var::make(out, {&weight}, [indices, D, sw = weight.shape()](const Tensor& g,
                                                                       GradNode& node) {
      const int64_t* pi = indices.data<int64_t>();
      const T* pg = g.data<T>();
      write_grad<T>(node, 0, sw, [&](T* dw, bool acc) {
        if (!acc) std::fill_n(dw, sw[0] * D, T(0));
        for (int64_t i = 0; i < indices.numel(); ++i) {
          for (int64_t j = 0; j < D; ++j) dw[pi[i] * D + j] += pg[i * D + j];
        }
      });
    });
  });
}

Var dropout(const Var& a, double p, uint64_t seed) {
  if (p < 0 || p >= 1) throw Error("dropout: p must be in [0, 1)");
  if (p == 0) return a;
  return dispatch_float(a.dtype(), [&]<class T>() {
    // The scaled mask is the saved state: backward is g * mask.
    Tensor mask = Tensor::empty(a.shape(), a.dtype());
    Tensor out = Tensor::empty(a.shape(), a.dtype());
    const T scale = static_cast<T>(1.0 / (1.0 - p));
    const uint64_t threshold = detail::drop_threshold(p);
    const T* px = a.data().data<T>();
    T* pm = mask.data<T>();
    T* po = out.data<T>();
    parallel_for(a.numel(), kElementwiseGrain, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) {
        pm[i] = detail::is_dropped(seed, static_cast<uint64_t>(i), threshold) ? T(0) : scale;
        po[i] = px[i] * pm[i];
      }
    });
    return Var::make(out, {&a}, [mask](const Tensor& g, GradNode& n) {
      Tensor gx = Tensor::empty(g.shape(), g.dtype());
      const T* pg = g.data<T>();
      const T* pm = mask.data<T>();
      T* pd = gx.data<T>();
      for (int64_t i = 0; i < gx.numel(); ++i) pd[i] = pg[i] * pm[i];
      n.add_grad(0, gx);
    });
  });
}

}  // namespace histpol::ag
