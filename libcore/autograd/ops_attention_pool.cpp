// Fused attention pooling (see ops.hpp). Per track the work is three thin GEMMs against the
// [n, d] patch block, so tracks are spread over threads and each block stays in cache.
#include <cmath>
#include <limits>

#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"

namespace histpol::ag {

Var attention_pool(const Var& x, const Var& u, const Tensor& key_padding_mask, double scale) {
  if (x.ndim() != 3 || u.ndim() != 2 || u.size(1) != x.size(2) || x.dtype() != u.dtype()) {
    throw Error("attention_pool: x " + shape_str(x.shape()) + " must be [T, n, d] and u " +
                shape_str(u.shape()) + " [H, d]");
  }
  const int64_t T = x.size(0), n = x.size(1), d = x.size(2), H = u.size(0);
  const bool has_mask = key_padding_mask.defined();
  if (has_mask && (key_padding_mask.dtype() != DType::kU8 || key_padding_mask.shape() != Shape{T, n})) {
    throw Error("attention_pool: key_padding_mask must be uint8 [T, n]");
  }
  return dispatch_float(x.dtype(), [&]<class T_>() {
    using S = T_;
    Tensor alpha = Tensor::empty({T, n, H}, x.dtype());
    Tensor out = Tensor::empty({T, H, d}, x.dtype());
    const S* px = x.data().data<S>();
    const S* pu = u.data().data<S>();
    S* pa = alpha.data<S>();
    S* po = out.data<S>();
    const uint8_t* pm = has_mask ? key_padding_mask.data<uint8_t>() : nullptr;
    gemm<S>(false, true, T * n, H, d, px, pu, pa, false);  // scores [T*n, H] in one GEMM
    parallel_for(T, 1, [&](int64_t b, int64_t e) {
      for (int64_t t = b; t < e; ++t) {
        S* at = pa + t * n * H;
        for (int64_t h = 0; h < H; ++h) {
          S m = -std::numeric_limits<S>::infinity();
          for (int64_t i = 0; i < n; ++i) {
            S& s = at[i * H + h];
            s = (pm && pm[t * n + i]) ? -std::numeric_limits<S>::infinity() : s * S(scale);
            m = std::max(m, s);
          }
          if (m == -std::numeric_limits<S>::infinity()) {  // all hidden: pool to zero
            for (int64_t i = 0; i < n; ++i) at[i * H + h] = 0;
            continue;
          }
          S sum = 0;
          for (int64_t i = 0; i < n; ++i) sum += (at[i * H + h] = std::exp(at[i * H + h] - m));
          const S inv = S(1) / sum;
          for (int64_t i = 0; i < n; ++i) at[i * H + h] *= inv;
        }
        gemm<S>(true, false, H, d, n, at, px + t * n * d, po + t * H * d, false);  // alpha^T X
      }
    });
    return Var::make(out, {&x, &u}, [=, xd = x.data(), ud = u.data()](const Tensor& g,
                                                                     GradNode& node) {
      const S* pg = g.data<S>();
      const S* px = xd.data<S>();
      const S* pu = ud.data<S>();
      const S* pa = alpha.data<S>();
      Tensor ds = Tensor::empty({T, n, H}, g.dtype());
      Tensor dx = node.needs(0) ? Tensor::empty({T, n, d}, g.dtype()) : Tensor();
      S* pds = ds.data<S>();
      parallel_for(T, 1, [&](int64_t b, int64_t e) {
        for (int64_t t = b; t < e; ++t) {
          const S* at = pa + t * n * H;
          const S* xt = px + t * n * d;
          const S* gt = pg + t * H * d;
          S* dst = pds + t * n * H;
          gemm<S>(false, true, n, H, d, xt, gt, dst, false);  // d alpha = X dZ^T
          if (dx.defined()) gemm<S>(false, false, n, d, H, at, gt, dx.data<S>() + t * n * d, false);
          for (int64_t h = 0; h < H; ++h) {  // softmax backward along i
            S dot = 0;
            for (int64_t i = 0; i < n; ++i) dot += at[i * H + h] * dst[i * H + h];
            for (int64_t i = 0; i < n; ++i) {
              dst[i * H + h] = at[i * H + h] * (dst[i * H + h] - dot) * S(scale);
            }
          }
          if (dx.defined()) gemm<S>(false, false, n, d, H, dst, pu, dx.data<S>() + t * n * d, true);
        }
      });
      write_grad<S>(node, 1, ud.shape(), [&](S* du, bool acc) {  // dU = dS^T X
        gemm<S>(true, false, H, d, T * n, pds, px, du, acc);
      });
      if (dx.defined()) node.add_grad(0, dx);
    });
  });
}

}  // namespace histpol::ag
