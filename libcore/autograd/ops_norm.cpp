// Layer norm and group norm. Forward saves only the input and per-row mean / rstd (llm.c); the
// backward uses the simplified form dx = rstd * (dxhat - mean(dxhat) - xhat * mean(dxhat*xhat)).
#include <cmath>

#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"

namespace histpol::ag {
namespace {

// Mean and reciprocal std of `count` values (population variance, as torch).
template <class T>
void moments(const T* x, int64_t count, double eps, T& mean, T& rstd) {
  double m = 0;
  for (int64_t i = 0; i < count; ++i) m += x[i];
  m /= static_cast<double>(count);
  double v = 0;
  for (int64_t i = 0; i < count; ++i) v += (x[i] - m) * (x[i] - m);
  v /= static_cast<double>(count);
  mean = static_cast<T>(m);
  rstd = static_cast<T>(1.0 / std::sqrt(v + eps));
}

void check_affine(const Var& p, int64_t size, const char* what) {
  if (p.defined() && (p.ndim() != 1 || p.size(0) != size)) {
    throw Error(std::string(what) + " of shape " + shape_str(p.shape()) + ", expected [" +
                std::to_string(size) + "]");
  }
}

}  // namespace

Var layer_norm(const Var& x, const Var& weight, const Var& bias, double eps) {
  const int64_t d = x.size(-1);
  check_affine(weight, d, "layer_norm weight");
  check_affine(bias, d, "layer_norm bias");
  const int64_t rows = d ? x.numel() / d : 0;
  return dispatch_float(x.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty(x.shape(), x.dtype());
    Tensor stats = Tensor::empty({rows, 2}, x.dtype());  // (mean, rstd) per row
    const T* px = x.data().data<T>();
    const T* pw = weight.defined() ? weight.data().data<T>() : nullptr;
    const T* pb = bias.defined() ? bias.data().data<T>() : nullptr;
    T* po = out.data<T>();
    T* ps = stats.data<T>();
    parallel_for(rows, std::max<int64_t>(1, kElementwiseGrain / (d + 1)), [&](int64_t b,
                                                                              int64_t e) {
      for (int64_t r = b; r < e; ++r) {
        const T* xr = px + r * d;
        T* yr = po + r * d;
        T mu, rs;
        moments(xr, d, eps, mu, rs);
        ps[2 * r] = mu;
        ps[2 * r + 1] = rs;
        for (int64_t j = 0; j < d; ++j) {
          const T h = (xr[j] - mu) * rs;
          yr[j] = (pw ? h * pw[j] : h) + (pb ? pb[j] : T(0));
        }
      }
    });
    Tensor keep_w = weight.defined() ? weight.data() : Tensor();
    const Var& w_or_x = weight.defined() ? weight : x;
    const Var& b_or_x = bias.defined() ? bias : x;
    const bool has_w = weight.defined(), has_b = bias.defined();
    return Var::make(out, {&x, &w_or_x, &b_or_x}, [=, xd = x.data()](const Tensor& g,
                                                                    GradNode& n) {
      const T* pg = g.data<T>();
      const T* px = xd.data<T>();
      const T* ps = stats.data<T>();
      const T* pw = has_w ? keep_w.data<T>() : nullptr;
      const int64_t grain = std::max<int64_t>(1, kElementwiseGrain / (d + 1));
      write_grad<T>(n, 0, xd.shape(), [&](T* dx, bool acc) {
        parallel_for(rows, grain, [&](int64_t b, int64_t e) {
          for (int64_t r = b; r < e; ++r) {
            const T* xr = px + r * d;
            const T* gr = pg + r * d;
            const T mu = ps[2 * r], rs = ps[2 * r + 1];
            T mean_dh = 0, mean_dhh = 0;
            for (int64_t j = 0; j < d; ++j) {
              const T dh = pw ? gr[j] * pw[j] : gr[j];
              mean_dh += dh;
              mean_dhh += dh * (xr[j] - mu) * rs;
            }
            mean_dh /= static_cast<T>(d);
            mean_dhh /= static_cast<T>(d);
            T* dr = dx + r * d;
            for (int64_t j = 0; j < d; ++j) {
              const T dh = pw ? gr[j] * pw[j] : gr[j];
              const T v = rs * (dh - mean_dh - (xr[j] - mu) * rs * mean_dhh);
              dr[j] = acc ? dr[j] + v : v;
            }
          }
        });
      });
      // Weight and bias gradients: column blocks in parallel, rows in a fixed order
      // (deterministic), each row's block read contiguously.
      auto column_sums = [&](size_t input, bool with_xhat) {
        write_grad<T>(n, input, Shape{d}, [&](T* dp, bool acc) {
          parallel_for(d, 64, [&](int64_t b, int64_t e) {
            if (!acc) std::fill(dp + b, dp + e, T(0));
            for (int64_t r = 0; r < rows; ++r) {
              const T* gr = pg + r * d;
              const T* xr = px + r * d;
              const T mu = ps[2 * r], rs = ps[2 * r + 1];
              for (int64_t j = b; j < e; ++j) dp[j] += with_xhat ? gr[j] * (xr[j] - mu) * rs : gr[j];
            }
          });
        });
      };
      if (has_w) column_sums(1, true);
      if (has_b) column_sums(2, false);
    });
  });
}

Var group_norm(const Var& x, int64_t groups, const Var& weight, const Var& bias, double eps) {
  if (x.ndim() < 2) throw Error("group_norm needs [N, C, *]");
  const int64_t N = x.size(0), C = x.size(1);
  if (groups <= 0 || C % groups != 0) {
    throw Error("group_norm: " + std::to_string(C) + " channels not divisible into " +
                std::to_string(groups) + " groups");
  }
  check_affine(weight, C, "group_norm weight");
  check_affine(bias, C, "group_norm bias");
  const int64_t S = C ? x.numel() / (N * C) : 0;  // spatial size
  const int64_t cg = C / groups, count = cg * S;
  return dispatch_float(x.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty(x.shape(), x.dtype());
    Tensor stats = Tensor::empty({N * groups, 2}, x.dtype());
    const T* px = x.data().data<T>();
    const T* pw = weight.defined() ? weight.data().data<T>() : nullptr;
    const T* pb = bias.defined() ? bias.data().data<T>() : nullptr;
    T* po = out.data<T>();
    T* ps = stats.data<T>();
    parallel_for(N * groups, 1, [&](int64_t b, int64_t e) {
      for (int64_t ng = b; ng < e; ++ng) {
        const int64_t off = ng * count, c0 = (ng % groups) * cg;
        T mu, rs;
        moments(px + off, count, eps, mu, rs);
        ps[2 * ng] = mu;
        ps[2 * ng + 1] = rs;
        for (int64_t c = 0; c < cg; ++c) {
          for (int64_t s = 0; s < S; ++s) {
            const int64_t i = off + c * S + s;
            const T h = (px[i] - mu) * rs;
            po[i] = (pw ? h * pw[c0 + c] : h) + (pb ? pb[c0 + c] : T(0));
          }
        }
      }
    });
    Tensor keep_w = weight.defined() ? weight.data() : Tensor();
    const Var& w_or_x = weight.defined() ? weight : x;
    const Var& b_or_x = bias.defined() ? bias : x;
    const bool has_w = weight.defined(), has_b = bias.defined();
    return Var::make(out, {&x, &w_or_x, &b_or_x}, [=, xd = x.data()](const Tensor& g,
                                                                    GradNode& n) {
      const T* pg = g.data<T>();
      const T* px = xd.data<T>();
      const T* ps = stats.data<T>();
      const T* pw = has_w ? keep_w.data<T>() : nullptr;
      write_grad<T>(n, 0, xd.shape(), [&](T* dx, bool acc) {
        parallel_for(N * groups, 1, [&](int64_t b, int64_t e) {
          for (int64_t ng = b; ng < e; ++ng) {
            const int64_t off = ng * count, c0 = (ng % groups) * cg;
            const T mu = ps[2 * ng], rs = ps[2 * ng + 1];
            T mean_dh = 0, mean_dhh = 0;
            for (int64_t i = 0; i < count; ++i) {
              const T dh = pw ? pg[off + i] * pw[c0 + i / S] : pg[off + i];
              mean_dh += dh;
              mean_dhh += dh * (px[off + i] - mu) * rs;
            }
            mean_dh /= static_cast<T>(count);
            mean_dhh /= static_cast<T>(count);
            for (int64_t i = 0; i < count; ++i) {
              const T dh = pw ? pg[off + i] * pw[c0 + i / S] : pg[off + i];
              const T v = rs * (dh - mean_dh - (px[off + i] - mu) * rs * mean_dhh);
              dx[off + i] = acc ? dx[off + i] + v : v;
            }
          }
        });
      });
      auto channel_sums = [&](size_t input, bool with_xhat) {
        write_grad<T>(n, input, Shape{C}, [&](T* dp, bool acc) {
          for (int64_t c = 0; c < C; ++c) {
            T s = 0;
            for (int64_t b = 0; b < N; ++b) {
              const int64_t ng = b * groups + c / cg;
              for (int64_t k = 0; k < S; ++k) {
                const int64_t i = (b * C + c) * S + k;
                s += with_xhat ? pg[i] * (px[i] - ps[2 * ng]) * ps[2 * ng + 1] : pg[i];
              }
            }
            dp[c] = acc ? dp[c] + s : s;
          }
        });
      };
      if (has_w) channel_sums(1, true);
      if (has_b) channel_sums(2, false);
    });
  });
}

}  // namespace histpol::ag
