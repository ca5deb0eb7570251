// Layer norm and group norm. Forward saves only the input and per-row mean / rstd (llm.c); the
// backward uses the simplified form dx = rstd * (dxhat - mean(dxhat) - xhat * mean(dxhat*xhat)).
#include <cmath>
#include <vector>

#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"

namespace histpol::ag {
namespace {

// Sums in eight independent double lanes, combined in a fixed order: the compiler vectorises
// the lanes (a single running sum is one dependent add per element), and the result does not
// depend on the thread count.
constexpr int kLanes = 8;

template <class T, class F>
double lane_sum(int64_t count, F term) {
  double lanes[kLanes] = {};
  int64_t i = 0;
  for (; i + kLanes <= count; i += kLanes)
    for (int l = 0; l < kLanes; ++l) lanes[l] += static_cast<double>(term(i + l));
  double tail = 0;
  for (; i < count; ++i) tail += static_cast<double>(term(i));
  return ((lanes[0] + lanes[1]) + (lanes[2] + lanes[3])) + ((lanes[4] + lanes[5]) + (lanes[6] + lanes[7])) + tail;
}

// Mean and reciprocal std of `count` values (population variance, as torch).
template <class T>
void moments(const T* x, int64_t count, double eps, T& mean, T& rstd) {
  const double m = lane_sum<T>(count, [&](int64_t i) { return x[i]; }) / static_cast<double>(count);
  const double v = lane_sum<T>(count, [&](int64_t i) { return (x[i] - m) * (x[i] - m); }) / static_cast<double>(count);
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
      // One pass per (sample, group) sums g and g * xhat per channel; they give the two group
      // means of the dx formula and, summed over samples, the weight and bias gradients. A
      // second pass over the same group writes dx. Inner loops run over contiguous positions.
      std::vector<double> sums(static_cast<size_t>(N * C) * 2);
      const bool need_x = n.needs(0);
      auto backward_group = [&](int64_t ng, T* dx, bool acc) {
        const int64_t nb = ng / groups, c0 = (ng % groups) * cg, off = ng * count;
        const T mu = ps[2 * ng], rs = ps[2 * ng + 1];
        double mean_dh = 0, mean_dhh = 0;
        for (int64_t c = 0; c < cg; ++c) {
          const T* gc = pg + off + c * S;
          const T* xc = px + off + c * S;
          const double sg = lane_sum<T>(S, [&](int64_t k) { return gc[k]; });
          const double sgx = lane_sum<T>(S, [&](int64_t k) { return gc[k] * ((xc[k] - mu) * rs); });
          double* out = sums.data() + (nb * C + c0 + c) * 2;
          out[0] = sg, out[1] = sgx;
          const double w = pw ? static_cast<double>(pw[c0 + c]) : 1.0;
          mean_dh += w * sg, mean_dhh += w * sgx;
        }
        if (!dx) return;
        const T m_dh = static_cast<T>(mean_dh / static_cast<double>(count));
        const T m_dhh = static_cast<T>(mean_dhh / static_cast<double>(count));
        for (int64_t c = 0; c < cg; ++c) {
          const T w = pw ? pw[c0 + c] : T(1);
          const T* gc = pg + off + c * S;
          const T* xc = px + off + c * S;
          T* dc = dx + off + c * S;
          for (int64_t k = 0; k < S; ++k) {
            const T v = rs * (gc[k] * w - m_dh - (xc[k] - mu) * rs * m_dhh);
            dc[k] = acc ? dc[k] + v : v;
          }
        }
      };
      if (need_x) {
        write_grad<T>(n, 0, xd.shape(), [&](T* dx, bool acc) {
          parallel_for(N * groups, 1, [&](int64_t b, int64_t e) {
            for (int64_t ng = b; ng < e; ++ng) backward_group(ng, dx, acc);
          });
        });
      } else {
        parallel_for(N * groups, 1, [&](int64_t b, int64_t e) {
          for (int64_t ng = b; ng < e; ++ng) backward_group(ng, nullptr, false);
        });
      }
      auto channel_sums = [&](size_t input, int which) {
        write_grad<T>(n, input, Shape{C}, [&](T* dp, bool acc) {
          for (int64_t c = 0; c < C; ++c) {
            double s = 0;
            for (int64_t b = 0; b < N; ++b) s += sums[static_cast<size_t>((b * C + c) * 2 + which)];
            dp[c] = acc ? dp[c] + static_cast<T>(s) : static_cast<T>(s);
          }
        });
      };
      if (has_w) channel_sums(1, 1);
      if (has_b) channel_sums(2, 0);
    });
  });
}

}  // namespace histpol::ag
