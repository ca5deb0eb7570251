// Convolution and pooling. conv2d lowers the whole batch to one NHWC im2col matrix with one row
// per output pixel, so forward and both weight/input gradients are each a single large GEMM
// rather than N small ones (the float64 and reference path). float32 runs implicit GEMMs instead
// (conv_kernel.hpp): the direct NCHW kernels for layers with few input channels (an RGB stem,
// detail::use_direct_conv), the NHWC ones, with no im2col matrix, for the rest.
// conv1d and max_pool1d are the 2-d kernels with a height of 1.
#include <algorithm>
#include <limits>
#include <type_traits>
#include <vector>

#include "libcore/autograd/conv_kernel.hpp"
#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"
#include "libcore/autograd/layout_transpose.hpp"

namespace histpol::ag {
namespace {

using detail::transpose_samples;

struct Geometry {
  int64_t N, C, H, W, KH, KW, SH, SW, PH, PW, OH, OW;
};

Geometry make_geometry(const Shape& x, int64_t kh, int64_t kw, int64_t sh, int64_t sw,
                       int64_t ph, int64_t pw, const char* op) {
  if (x.size() != 4) throw Error(std::string(op) + ": expected a 4-d [N, C, H, W] input");
  if (sh <= 0 || sw <= 0 || ph < 0 || pw < 0) throw Error(std::string(op) + ": bad stride/padding");
  Geometry g{x[0], x[1], x[2], x[3], kh, kw, sh, sw, ph, pw, 0, 0};
  g.OH = (g.H + 2 * ph - kh) / sh + 1;
  g.OW = (g.W + 2 * pw - kw) / sw + 1;
  if (g.H + 2 * ph < kh || g.W + 2 * pw < kw || g.OH <= 0 || g.OW <= 0) {
    throw Error(std::string(op) + ": kernel larger than the padded input " + shape_str(x));
  }
  return g;
}

// The input is first transposed to channels-last (NHWC): every kernel tap then reads or writes
// C contiguous values, instead of KW-long runs scattered over C planes. Column order is
// therefore (kh, kw, c), and the weight is permuted to [O, KH, KW, C] to match.

// x [N, C, H, W] -> [N, H, W, C] (inverse = false), or back (inverse = true).
template <class T>
void to_channels_last(const Geometry& g, const T* src, T* dst, bool inverse) {
  if (inverse) {
    transpose_samples(g.N, g.H * g.W, g.C, src, dst);
  } else {
    transpose_samples(g.N, g.C, g.H * g.W, src, dst);
  }
}

// col[(n, oh, ow), (kh, kw, c)] = x_nhwc[n, oh*s - p + kh, ow*s - p + kw, c] (0 outside).
template <class T>
void im2col(const Geometry& g, const T* x, T* col) {
  const int64_t ckk = g.C * g.KH * g.KW;
  parallel_for(g.N * g.OH, 1, [&](int64_t b, int64_t e) {
    for (int64_t r = b; r < e; ++r) {
      const int64_t n = r / g.OH, oh = r % g.OH;
      for (int64_t ow = 0; ow < g.OW; ++ow) {
        T* row = col + ((n * g.OH + oh) * g.OW + ow) * ckk;
        for (int64_t i = 0; i < g.KH; ++i) {
          const int64_t h = oh * g.SH - g.PH + i;
          for (int64_t j = 0; j < g.KW; ++j, row += g.C) {
            const int64_t w = ow * g.SW - g.PW + j;
            if (h >= 0 && h < g.H && w >= 0 && w < g.W) {
              const T* src = x + ((n * g.H + h) * g.W + w) * g.C;
              if (g.C < 16) {  // a few channels (an RGB input): no memcpy call per tap
                for (int64_t c = 0; c < g.C; ++c) row[c] = src[c];
              } else {
                std::copy_n(src, g.C, row);
              }
            } else {
              std::fill_n(row, g.C, T(0));
            }
          }
        }
      }
    }
  });
}

// The adjoint of im2col: adds every column entry back onto its input pixel. Samples are
// disjoint, so splitting by sample is race-free.
template <class T>
void col2im(const Geometry& g, const T* col, T* dx) {
  const int64_t ckk = g.C * g.KH * g.KW;
  parallel_for(g.N, 1, [&](int64_t b, int64_t e) {
    for (int64_t n = b; n < e; ++n) {
      for (int64_t oh = 0; oh < g.OH; ++oh) {
        for (int64_t ow = 0; ow < g.OW; ++ow) {
          const T* row = col + ((n * g.OH + oh) * g.OW + ow) * ckk;
          for (int64_t i = 0; i < g.KH; ++i) {
            const int64_t h = oh * g.SH - g.PH + i;
            for (int64_t j = 0; j < g.KW; ++j, row += g.C) {
              const int64_t w = ow * g.SW - g.PW + j;
              if (h < 0 || h >= g.H || w < 0 || w >= g.W) continue;
              T* dst = dx + ((n * g.H + h) * g.W + w) * g.C;
              for (int64_t c = 0; c < g.C; ++c) dst[c] += row[c];
            }
          }
        }
      }
    }
  });
}

// A sum in 16 interleaved partial sums (lane l takes elements l, l + 16, ... of each run),
// added up in a fixed order at the end: vectorisable, unlike one running sum, and still the same
// order for any thread count.
template <class T>
struct LaneSum {
  T lane[16] = {};
  void add(const T* v, int64_t n) {
    int64_t i = 0;
    for (; i + 16 <= n; i += 16)
      for (int l = 0; l < 16; ++l) lane[l] += v[i + l];
    for (int l = 0; i < n; ++i, ++l) lane[l] += v[i];
  }
  T total() const {
    T s = 0;
    for (T v : lane) s += v;
    return s;
  }
};

// dbias[o] = the sum of gout over samples and pixels.
template <class T>
void conv_bias_grad(GradNode& n, const T* gout, int64_t N, int64_t O, int64_t P) {
  write_grad<T>(n, 2, Shape{O}, [&](T* db, bool acc) {
    parallel_for(O, 1, [&](int64_t lo, int64_t hi) {
      for (int64_t o = lo; o < hi; ++o) {
        LaneSum<T> s;
        for (int64_t i = 0; i < N; ++i) s.add(gout + (i * O + o) * P, P);
        db[o] = acc ? db[o] + s.total() : s.total();
      }
    });
  });
}

// float32 layers with many input channels: the NHWC implicit GEMM of conv_kernel.hpp. The
// image is transposed to channels-last once (and kept for the weight gradient, 1/(KH*KW) of an
// im2col matrix); the kernels write the NCHW output and read the NCHW output gradient
// themselves, and only the input gradient crosses layouts in memory.
Var conv2d_nhwc(const Var& x, const Var& weight, const Var& bias, const Geometry& g) {
  const detail::ConvShape s{g.N,  g.C,  g.H,  g.W,  weight.size(0), g.KH, g.KW,
                            g.SH, g.SW, g.PH, g.PW, g.OH,           g.OW};
  const int64_t O = s.O, K = g.C * g.KH * g.KW, P = g.OH * g.OW, KK = g.KH * g.KW;
  const bool has_bias = bias.defined();
  Tensor x_nhwc = Tensor::empty({g.N, g.H, g.W, g.C});
  to_channels_last(g, x.data().data<float>(), x_nhwc.data<float>(), false);
  // [O, C, KH, KW] -> [O, KH, KW, C], the (kh, kw, c) column order.
  Tensor w_perm = Tensor::empty({O, K});
  const float* pw0 = weight.data().data<float>();
  float* pwp = w_perm.data<float>();
  for (int64_t o = 0; o < O; ++o)
    for (int64_t c = 0; c < g.C; ++c)
      for (int64_t t = 0; t < KK; ++t) pwp[(o * KK + t) * g.C + c] = pw0[(o * g.C + c) * KK + t];
  Tensor out = Tensor::empty({g.N, O, g.OH, g.OW});
  detail::conv2d_nhwc_forward(s, x_nhwc.data<float>(), pwp,
                              has_bias ? bias.data().data<float>() : nullptr, out.data<float>());
  Tensor keep_x = weight.requires_grad() ? x_nhwc : Tensor();
  Tensor keep_w = x.requires_grad() ? w_perm : Tensor();
  const Var& b_or_x = has_bias ? bias : x;
  return Var::make(out, {&x, &weight, &b_or_x}, [=, sw = weight.shape(), sx = x.shape()](
                                                    const Tensor& gout, GradNode& n) {
    const float* pg = gout.data<float>();
    if (has_bias) conv_bias_grad<float>(n, pg, s.N, O, P);
    if (n.needs(1)) {
      Tensor dw_perm = Tensor::empty({O, K});
      detail::conv2d_nhwc_backward_weight(s, pg, keep_x.data<float>(), dw_perm.data<float>());
      write_grad<float>(n, 1, sw, [&](float* dw, bool acc) {
        const float* src = dw_perm.data<float>();
        for (int64_t o = 0; o < O; ++o)
          for (int64_t c = 0; c < g.C; ++c)
            for (int64_t t = 0; t < KK; ++t) {
              const float v = src[(o * KK + t) * g.C + c];
              float& d = dw[(o * g.C + c) * KK + t];
              d = acc ? d + v : v;
            }
      });
    }
    if (n.needs(0)) {
      Tensor dx_nhwc = Tensor::empty({g.N, g.H, g.W, g.C});
      detail::conv2d_nhwc_backward_input(s, pg, keep_w.data<float>(), dx_nhwc.data<float>());
      Tensor dx = Tensor::empty(sx);
      to_channels_last(g, dx_nhwc.data<float>(), dx.data<float>(), true);
      n.add_grad(0, dx);
    }
  });
}

// float32 through conv_kernel.hpp: no im2col matrix, no layout transposes.
Var conv2d_direct(const Var& x, const Var& weight, const Var& bias, const Geometry& g) {
  const detail::ConvShape s{g.N,  g.C,  g.H,  g.W,  weight.size(0), g.KH, g.KW,
                            g.SH, g.SW, g.PH, g.PW, g.OH,           g.OW};
  const bool has_bias = bias.defined();
  Tensor out = Tensor::empty({g.N, s.O, g.OH, g.OW});
  detail::conv2d_direct_forward(s, x.data().data<float>(), weight.data().data<float>(),
                                has_bias ? bias.data().data<float>() : nullptr,
                                out.data<float>());
  Tensor keep_x = weight.requires_grad() ? x.data() : Tensor();
  Tensor keep_w = x.requires_grad() ? weight.data() : Tensor();
  const Var& b_or_x = has_bias ? bias : x;
  return Var::make(out, {&x, &weight, &b_or_x}, [=, sw = weight.shape(), sx = x.shape()](
                                                    const Tensor& gout, GradNode& n) {
    const float* pg = gout.data<float>();
    write_grad<float>(n, 1, sw, [&](float* dw, bool acc) {
      detail::conv2d_direct_backward_weight(s, pg, keep_x.data<float>(), dw, acc);
    });
    if (has_bias) conv_bias_grad<float>(n, pg, s.N, s.O, s.OH * s.OW);
    if (n.needs(0)) {
      Tensor dx = Tensor::empty(sx);
      detail::conv2d_direct_backward_input(s, pg, keep_w.data<float>(), dx.data<float>());
      n.add_grad(0, dx);
    }
  });
}

Var conv2d_impl(const Var& x, const Var& weight, const Var& bias, int64_t sh, int64_t sw,
                int64_t ph, int64_t pw) {
  if (weight.ndim() != 4 || x.ndim() != 4 || weight.size(1) != x.size(1)) {
    throw Error("conv: input " + shape_str(x.shape()) + " does not match weight " +
                shape_str(weight.shape()) + " ([out, in, kh, kw])");
  }
  const Geometry g = make_geometry(x.shape(), weight.size(2), weight.size(3), sh, sw, ph, pw,
                                   "conv");
  const int64_t O = weight.size(0), ckk = g.C * g.KH * g.KW, P = g.OH * g.OW, KK = g.KH * g.KW;
  const bool has_bias = bias.defined();
  if (has_bias && (bias.ndim() != 1 || bias.size(0) != O)) throw Error("conv: bias size mismatch");
  // Which layers run direct: conv_kernel.hpp (few input channels, where im2col and the layout
  // transposes of a large, thin image cost more than its FLOPs).
  if (x.dtype() == DType::kF32 && weight.dtype() == DType::kF32 && detail::use_direct_conv(ckk)) {
    return conv2d_direct(x, weight, bias, g);
  }
  if (x.dtype() == DType::kF32 && weight.dtype() == DType::kF32 && detail::use_nhwc_conv(ckk)) {
    return conv2d_nhwc(x, weight, bias, g);
  }
  return dispatch_float(x.dtype(), [&]<class T>() {
    Tensor col = Tensor::empty({g.N * P, ckk}, x.dtype());
    {
      Tensor x_nhwc = Tensor::empty({g.N, g.H, g.W, g.C}, x.dtype());
      to_channels_last(g, x.data().data<T>(), x_nhwc.data<T>(), false);
      im2col(g, x_nhwc.data<T>(), col.data<T>());
    }
    // [O, C, KH, KW] -> [O, KH, KW, C], matching the column order.
    Tensor w_perm = Tensor::empty({O, ckk}, x.dtype());
    const T* pw0 = weight.data().data<T>();
    T* pwp = w_perm.data<T>();
    for (int64_t o = 0; o < O; ++o)
      for (int64_t c = 0; c < g.C; ++c)
        for (int64_t t = 0; t < KK; ++t) pwp[(o * KK + t) * g.C + c] = pw0[(o * g.C + c) * KK + t];
    // out_nhwc [N*P, O] = col W^T: the long pixel axis is the GEMM's row axis and O (a multiple
    // of 32 in practice) its column axis, which fills the kernel's 12 x 32 tiles exactly; W is
    // the small, transposed operand. One tiled transpose per sample (adding the bias) gives the
    // NCHW output.
    Tensor out_nhwc = Tensor::empty({g.N * P, O}, x.dtype());
    gemm<T>(false, true, g.N * P, O, ckk, col.data<T>(), pwp, out_nhwc.data<T>(), false);
    Tensor out = Tensor::empty({g.N, O, g.OH, g.OW}, x.dtype());
    transpose_samples(g.N, P, O, out_nhwc.data<T>(), out.data<T>(),
                      has_bias ? bias.data().data<T>() : nullptr);
    Tensor keep_col = weight.requires_grad() ? col : Tensor();
    Tensor keep_w = x.requires_grad() ? w_perm : Tensor();
    const Var& b_or_x = has_bias ? bias : x;
    return Var::make(out, {&x, &weight, &b_or_x}, [=, sw = weight.shape()](const Tensor& gout,
                                                                         GradNode& n) {
      // Back to the [O, N*P] layout of out_t: contiguous runs again.
      Tensor g_t = Tensor::empty({O, g.N * P}, gout.dtype());
      const T* pg = gout.data<T>();
      T* pgt = g_t.data<T>();
      parallel_for(g.N * O, 1, [&](int64_t b, int64_t e) {
        for (int64_t no = b; no < e; ++no) {
          const int64_t s = no / O, o = no % O;
          std::copy_n(pg + no * P, P, pgt + o * g.N * P + s * P);
        }
      });
      if (n.needs(1)) {  // dW = G_t col, in [O, KH, KW, C] order, then back to torch's layout
        Tensor dw_perm = Tensor::empty({O, ckk}, gout.dtype());
        gemm<T>(false, false, O, ckk, g.N * P, pgt, keep_col.data<T>(), dw_perm.data<T>(), false);
        write_grad<T>(n, 1, sw, [&](T* dw, bool acc) {
          const T* src = dw_perm.data<T>();
          for (int64_t o = 0; o < O; ++o)
            for (int64_t c = 0; c < g.C; ++c)
              for (int64_t t = 0; t < KK; ++t) {
                const T v = src[(o * KK + t) * g.C + c];
                T& d = dw[(o * g.C + c) * KK + t];
                d = acc ? d + v : v;
              }
        });
      }
      if (has_bias) {
        write_grad<T>(n, 2, Shape{O}, [&](T* db, bool acc) {
          parallel_for(O, 1, [&](int64_t lo, int64_t hi) {
            for (int64_t o = lo; o < hi; ++o) {
              LaneSum<T> s;
              s.add(pgt + o * g.N * P, g.N * P);
              db[o] = acc ? db[o] + s.total() : s.total();
            }
          });
        });
      }
      if (!n.needs(0)) return;
      Tensor dcol = Tensor::empty({g.N * P, ckk}, gout.dtype());
      gemm<T>(true, false, g.N * P, ckk, O, pgt, keep_w.data<T>(), dcol.data<T>(), false);
      Tensor dx_nhwc = Tensor::zeros({g.N, g.H, g.W, g.C}, gout.dtype());
      col2im(g, dcol.data<T>(), dx_nhwc.data<T>());
      Tensor dx = Tensor::empty({g.N, g.C, g.H, g.W}, gout.dtype());
      to_channels_last(g, dx_nhwc.data<T>(), dx.data<T>(), true);
      n.add_grad(0, dx);
    });
  });
}

Var pool2d(const Var& x, int64_t kh, int64_t kw, int64_t sh, int64_t sw, int64_t ph, int64_t pw,
           bool is_max) {
  const Geometry g = make_geometry(x.shape(), kh, kw, sh, sw, ph, pw, "pool");
  if (ph * 2 > kh || pw * 2 > kw) throw Error("pool: padding must be at most half the kernel");
  const int64_t planes = g.N * g.C, P = g.OH * g.OW;
  return dispatch_float(x.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty({g.N, g.C, g.OH, g.OW}, x.dtype());
    Tensor arg = is_max ? Tensor::empty({planes * P}, DType::kI64) : Tensor();
    const T* px = x.data().data<T>();
    T* po = out.data<T>();
    int64_t* pa = is_max ? arg.data<int64_t>() : nullptr;
    parallel_for(planes, 1, [&](int64_t b, int64_t e) {
      for (int64_t pl = b; pl < e; ++pl) {
        const T* plane = px + pl * g.H * g.W;
        for (int64_t oh = 0; oh < g.OH; ++oh) {
          for (int64_t ow = 0; ow < g.OW; ++ow) {
            T best = -std::numeric_limits<T>::infinity(), s = 0;
            int64_t at = -1;
            for (int64_t i = 0; i < kh; ++i) {
              const int64_t h = oh * sh - ph + i;
              if (h < 0 || h >= g.H) continue;
              for (int64_t j = 0; j < kw; ++j) {
                const int64_t w = ow * sw - pw + j;
                if (w < 0 || w >= g.W) continue;
                const T v = plane[h * g.W + w];
                s += v;
                if (v > best) best = v, at = h * g.W + w;
              }
            }
            const int64_t o = pl * P + oh * g.OW + ow;
            // Average pooling counts padding, as torch's count_include_pad=True default.
            po[o] = is_max ? best : s / static_cast<T>(kh * kw);
            if (is_max) pa[o] = at;
          }
        }
      }
    });
    return Var::make(out, {&x}, [=](const Tensor& gout, GradNode& n) {
      Tensor dx = Tensor::zeros({g.N, g.C, g.H, g.W}, gout.dtype());
      const T* pg = gout.data<T>();
      T* pd = dx.data<T>();
      parallel_for(planes, 1, [&](int64_t b, int64_t e) {
        for (int64_t pl = b; pl < e; ++pl) {
          T* plane = pd + pl * g.H * g.W;
          for (int64_t p = 0; p < P; ++p) {
            const int64_t o = pl * P + p;
            if (is_max) {
              plane[arg.data<int64_t>()[o]] += pg[o];
              continue;
            }
            const int64_t oh = p / g.OW, ow = p % g.OW;
            const T share = pg[o] / static_cast<T>(kh * kw);
            for (int64_t i = 0; i < kh; ++i) {
              const int64_t h = oh * sh - ph + i;
              if (h < 0 || h >= g.H) continue;
              for (int64_t j = 0; j < kw; ++j) {
                const int64_t w = ow * sw - pw + j;
                if (w >= 0 && w < g.W) plane[h * g.W + w] += share;
              }
            }
          }
        }
      });
      n.add_grad(0, dx);
    });
  });
}

}  // namespace

Var conv2d(const Var& x, const Var& weight, const Var& bias, int64_t stride, int64_t padding) {
  return conv2d_impl(x, weight, bias, stride, stride, padding, padding);
}

Var conv1d(const Var& x, const Var& weight, const Var& bias, int64_t stride, int64_t padding) {
  if (x.ndim() != 3 || weight.ndim() != 3) throw Error("conv1d: expected [N, C, L] and [O, C, K]");
  Var y = conv2d_impl(unsqueeze(x, 2), unsqueeze(weight, 2), bias, 1, stride, 0, padding);
  return squeeze(y, 2);
}

Var max_pool2d(const Var& x, int64_t kernel, int64_t stride, int64_t padding) {
  return pool2d(x, kernel, kernel, stride, stride, padding, padding, true);
}

Var avg_pool2d(const Var& x, int64_t kernel, int64_t stride, int64_t padding) {
  return pool2d(x, kernel, kernel, stride, stride, padding, padding, false);
}

Var max_pool1d(const Var& x, int64_t kernel, int64_t stride, int64_t padding) {
  if (x.ndim() != 3) throw Error("max_pool1d: expected [N, C, L]");
  return squeeze(pool2d(unsqueeze(x, 2), 1, kernel, 1, stride, 0, padding, true), 2);
}

Var global_avg_pool(const Var& x) {
  if (x.ndim() < 3) throw Error("global_avg_pool: expected [N, C, *]");
  return mean(reshape(x, {x.size(0), x.size(1), -1}), 2);
}

}  // namespace histpol::ag
