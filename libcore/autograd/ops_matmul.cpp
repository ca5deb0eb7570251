// Matrix products: matmul (plain and batched) and the fused linear layer. All GEMMs go through
// gemm() (parallel.hpp: histpol's float32 kernel, Eigen for float64); transposes are GEMM
// flags, never materialised copies.
#include <algorithm>

#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"

namespace histpol::ag {
namespace {

// Small per-batch GEMMs are spread over threads by batch; large ones let gemm() split each.
constexpr int64_t kSmallGemmFlops = 2 * 96 * 96 * 96;

template <class T, class F>
void for_each_batch(int64_t batch, int64_t flops_each, F f) {
  if (flops_each < kSmallGemmFlops) {
    parallel_for(batch, 1, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) f(i);
    });
  } else {
    for (int64_t i = 0; i < batch; ++i) f(i);
  }
}

}  // namespace

Var matmul(const Var& a, const Var& b) {
  if (a.ndim() < 2 || b.ndim() < 2) throw Error("matmul needs operands of at least 2 dims");
  if (a.dtype() != b.dtype()) throw Error("matmul: dtypes differ");
  const int64_t m = a.size(-2), k = a.size(-1), n = b.size(-1);
  if (b.size(-2) != k) {
    throw Error("matmul: " + shape_str(a.shape()) + " @ " + shape_str(b.shape()));
  }
  Shape out_shape = a.shape();
  out_shape.back() = n;
  const bool shared_b = b.ndim() == 2;
  const int64_t batch = a.numel() / (m * k == 0 ? 1 : m * k);
  if (!shared_b) {
    Shape ba(a.shape().begin(), a.shape().end() - 2), bb(b.shape().begin(), b.shape().end() - 2);
    if (ba != bb) {
      throw Error("matmul: batch dims of " + shape_str(a.shape()) + " and " +
                  shape_str(b.shape()) + " differ (only a 2-d rhs broadcasts)");
    }
  }
  return dispatch_float(a.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty(out_shape, a.dtype());
    const T* pa = a.data().data<T>();
    const T* pb = b.data().data<T>();
    T* po = out.data<T>();
    if (shared_b) {
      gemm<T>(false, false, batch * m, n, k, pa, pb, po, false);
    } else {
      for_each_batch<T>(batch, 2 * m * n * k, [&](int64_t i) {
        gemm<T>(false, false, m, n, k, pa + i * m * k, pb + i * k * n, po + i * m * n, false);
      });
    }
    Tensor keep_a = b.requires_grad() ? a.data() : Tensor();
    Tensor keep_b = a.requires_grad() ? b.data() : Tensor();
    return Var::make(out, {&a, &b}, [=, sa = a.shape(), sb = b.shape()](const Tensor& g,
                                                                       GradNode& node) {
      const T* pg = g.data<T>();
      write_grad<T>(node, 0, sa, [&](T* da, bool acc) {  // dA = G B^T
        const T* bb = keep_b.data<T>();
        if (shared_b) {
          gemm<T>(false, true, batch * m, k, n, pg, bb, da, acc);
        } else {
          for_each_batch<T>(batch, 2 * m * n * k, [&](int64_t i) {
            gemm<T>(false, true, m, k, n, pg + i * m * n, bb + i * k * n, da + i * m * k, acc);
          });
        }
      });
      write_grad<T>(node, 1, sb, [&](T* db, bool acc) {  // dB = A^T G
        const T* aa = keep_a.data<T>();
        if (shared_b) {
          gemm<T>(true, false, k, n, batch * m, aa, pg, db, acc);
        } else {
          for_each_batch<T>(batch, 2 * m * n * k, [&](int64_t i) {
            gemm<T>(true, false, k, n, m, aa + i * m * k, pg + i * m * n, db + i * k * n, acc);
          });
        }
      });
    });
  });
}

Var linear(const Var& x, const Var& weight, const Var& bias) {
  if (weight.ndim() != 2 || x.ndim() < 1 || x.size(-1) != weight.size(1)) {
    throw Error("linear: input " + shape_str(x.shape()) + " does not match weight " +
                shape_str(weight.shape()) + " ([out, in])");
  }
  const int64_t in = weight.size(1), out_f = weight.size(0);
  const bool has_bias = bias.defined();
  if (has_bias && (bias.ndim() != 1 || bias.size(0) != out_f)) {
    throw Error("linear: bias " + shape_str(bias.shape()) + " does not match " +
                std::to_string(out_f) + " outputs");
  }
  const int64_t rows = in ? x.numel() / in : 0;
  Shape out_shape = x.shape();
  out_shape.back() = out_f;
  return dispatch_float(x.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty(out_shape, x.dtype());
    T* po = out.data<T>();
    gemm<T>(false, true, rows, out_f, in, x.data().data<T>(), weight.data().data<T>(), po, false);
    if (has_bias) {
      const T* pb = bias.data().data<T>();
      parallel_for(rows, std::max<int64_t>(1, kElementwiseGrain / (out_f + 1)),
                   [&](int64_t b, int64_t e) {
                     for (int64_t r = b; r < e; ++r) {
                       T* row = po + r * out_f;
                       for (int64_t j = 0; j < out_f; ++j) row[j] += pb[j];
                     }
                   });
    }
    Tensor keep_x = weight.requires_grad() ? x.data() : Tensor();
    Tensor keep_w = x.requires_grad() ? weight.data() : Tensor();
    const Var& b_or_x = has_bias ? bias : x;  // placeholder keeps the input count fixed
    return Var::make(
        out, {&x, &weight, &b_or_x},
        [=, sx = x.shape(), sw = weight.shape()](const Tensor& g, GradNode& n) {
          const T* pg = g.data<T>();
          write_grad<T>(n, 0, sx, [&](T* dx, bool acc) {  // dX = G W
            gemm<T>(false, false, rows, in, out_f, pg, keep_w.data<T>(), dx, acc);
          });
          write_grad<T>(n, 1, sw, [&](T* dw, bool acc) {  // dW = G^T X
            gemm<T>(true, false, out_f, in, rows, pg, keep_x.data<T>(), dw, acc);
          });
          if (has_bias) {
            write_grad<T>(n, 2, Shape{out_f}, [&](T* db, bool acc) {
              // Column ranges in parallel; each column still sums its rows in order.
              const int64_t grain = std::max<int64_t>(16, kElementwiseGrain / (rows + 1));
              parallel_for(out_f, grain, [&](int64_t lo, int64_t hi) {
                if (!acc) std::fill(db + lo, db + hi, T(0));
                for (int64_t r = 0; r < rows; ++r) {
                  const T* row = pg + r * out_f;
                  for (int64_t j = lo; j < hi; ++j) db[j] += row[j];
                }
              });
            });
          }
        });
  });
}

}  // namespace histpol::ag
