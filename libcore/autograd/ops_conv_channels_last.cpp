// Channels-last convolution: activations stay [N, H, W, C] from layer to layer, so the NHWC
// implicit GEMM (conv_nhwc.cpp) reads its input and writes its output with no layout transpose,
// and the bias and a ReLU are its epilogue. The reference is the composition with conv2d.
#include <algorithm>
#include <string>
#include <vector>

#include "libcore/autograd/conv_kernel.hpp"
#include "libcore/autograd/layout_transpose.hpp"
#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"

namespace histpol::ag {
namespace {

// [N, A, B] -> [N, B, A] per sample, with the transpose back as its gradient.
Var swap_inner(const Var& x, int64_t A, int64_t B, const Shape& out_shape) {
  return dispatch_float(x.dtype(), [&]<class T>() {
    Tensor out = Tensor::empty(out_shape, x.dtype());
    const int64_t N = x.size(0);
    detail::transpose_samples(N, A, B, x.data().data<T>(), out.data<T>());
    return Var::make(out, {&x}, [=, in_shape = x.shape()](const Tensor& g, GradNode& n) {
      Tensor dx = Tensor::empty(in_shape, g.dtype());
      detail::transpose_samples(N, B, A, g.data<T>(), dx.data<T>());
      n.add_grad(0, dx);
    });
  });
}

// [O, C, KH, KW] -> [O, KH, KW, C] (inverse = false), the NHWC kernels' (kh, kw, c) k order, or
// back, adding into dst when accumulate: a [C, KK] <-> [KK, C] transpose per output channel.
void permute_weight(const float* src, float* dst, int64_t O, int64_t C, int64_t KK, bool inverse,
                    bool accumulate) {
  parallel_for(O, std::max<int64_t>(1, 16384 / (C * KK)), [&](int64_t lo, int64_t hi) {
    // At least 8192 floats (a 512 x 4 x 4 or 256 x 5 x 5 layer) on first use, so a helper
    // thread that first meets the widest layer late does not allocate in the steady state.
    thread_local std::vector<float> tmp_buf;
    if (static_cast<int64_t>(tmp_buf.size()) < C * KK) {
      tmp_buf.resize(static_cast<size_t>(std::max<int64_t>(C * KK, 8192)));
    }
    for (int64_t o = lo; o < hi; ++o) {
      const float* s = src + o * C * KK;
      float* d = dst + o * C * KK;
      if (!inverse) {
        detail::transpose_tiles(s, C, KK, d, static_cast<const float*>(nullptr));
      } else if (!accumulate) {
        detail::transpose_tiles(s, KK, C, d, static_cast<const float*>(nullptr));
      } else {
        float* t = tmp_buf.data();
        detail::transpose_tiles(s, KK, C, t, static_cast<const float*>(nullptr));
        for (int64_t i = 0; i < C * KK; ++i) d[i] += t[i];
      }
    }
  });
}

}  // namespace

Var to_channels_last(const Var& x) {
  if (x.ndim() != 4) throw Error("to_channels_last: expected [N, C, H, W], got " + shape_str(x.shape()));
  const int64_t C = x.size(1), HW = x.size(2) * x.size(3);
  return swap_inner(x, C, HW, {x.size(0), x.size(2), x.size(3), C});
}

Var to_channels_first(const Var& x) {
  if (x.ndim() != 4) throw Error("to_channels_first: expected [N, H, W, C], got " + shape_str(x.shape()));
  const int64_t C = x.size(3), HW = x.size(1) * x.size(2);
  return swap_inner(x, HW, C, {x.size(0), C, x.size(1), x.size(2)});
}

Var global_avg_pool_channels_last(const Var& x) {
  if (x.ndim() != 4) throw Error("global_avg_pool_channels_last: expected [N, H, W, C]");
  return mean(reshape(x, {x.size(0), -1, x.size(3)}), 1);
}

Var conv2d_channels_last(const Var& x, const Var& weight, const Var& bias, int64_t stride,
                         int64_t padding, bool relu) {
  if (weight.ndim() != 4 || x.ndim() != 4 || weight.size(1) != x.size(3)) {
    throw Error("conv2d_channels_last: input " + shape_str(x.shape()) + " ([N, H, W, C]) does not match weight " +
                shape_str(weight.shape()) + " ([out, in, kh, kw])");
  }
  if (x.dtype() != DType::kF32 || weight.dtype() != DType::kF32 ||
      !detail::use_channels_last_conv()) {
    const Var y = conv2d(to_channels_first(x), weight, bias, stride, padding);
    return to_channels_last(relu ? ag::relu(y) : y);
  }
  if (stride <= 0 || padding < 0) throw Error("conv2d_channels_last: bad stride/padding");
  const int64_t N = x.size(0), H = x.size(1), W = x.size(2), C = x.size(3);
  const int64_t O = weight.size(0), KH = weight.size(2), KW = weight.size(3), KK = KH * KW;
  const int64_t OH = (H + 2 * padding - KH) / stride + 1, OW = (W + 2 * padding - KW) / stride + 1;
  if (H + 2 * padding < KH || W + 2 * padding < KW || OH <= 0 || OW <= 0) {
    throw Error("conv2d_channels_last: kernel larger than the padded input " + shape_str(x.shape()));
  }
  const bool has_bias = bias.defined();
  if (has_bias && (bias.ndim() != 1 || bias.size(0) != O)) {
    throw Error("conv2d_channels_last: bias size mismatch");
  }
  const detail::ConvShape s{N, C, H, W, O, KH, KW, stride, stride, padding, padding, OH, OW};
  const int64_t K = C * KK, M = N * OH * OW;
  Tensor w_perm = Tensor::empty({O, K});
  permute_weight(weight.data().data<float>(), w_perm.data<float>(), O, C, KK, false, false);
  Tensor out = Tensor::empty({N, OH, OW, O});
  // Few input channels: the forward writes the im2col matrix, and the weight gradient reuses it.
  const int64_t col_width = detail::conv2d_nhwc_col_width(s);
  Tensor col = col_width > 0 ? Tensor::empty({M, col_width}) : Tensor();
  // The ReLU's mask, one bit an output, is all the backward needs of the output.
  const bool any_grad = grad_enabled() && (x.requires_grad() || weight.requires_grad() ||
                                           (has_bias && bias.requires_grad()));
  Tensor mask = relu && any_grad ? Tensor::empty({M * detail::relu_mask_words(O) * 2}, DType::kU8)
                                 : Tensor();
  auto mask_of = [](const Tensor& t) {
    return t.defined() ? reinterpret_cast<uint16_t*>(const_cast<uint8_t*>(t.data<uint8_t>())) : nullptr;
  };
  detail::conv2d_nhwc_forward(s, x.data().data<float>(), w_perm.data<float>(),
                              has_bias ? bias.data().data<float>() : nullptr, out.data<float>(),
                              detail::Layout::kNhwc, relu,
                              col_width > 0 ? col.data<float>() : nullptr, mask_of(mask));
  Tensor keep_col = weight.requires_grad() ? col : Tensor();
  Tensor keep_x = weight.requires_grad() && col_width == 0 ? x.data() : Tensor();
  Tensor keep_w = x.requires_grad() ? w_perm : Tensor();

  const Var& b_or_x = has_bias ? bias : x;
  return Var::make(out, {&x, &weight, &b_or_x}, [=, sw = weight.shape(), sx = x.shape()](
                                                    const Tensor& gout, GradNode& n) {
    // The ReLU's mask and the bias gradient ride on the weight gradient's pass over gout (or,
    // with no weight gradient, the bias gradient takes a pass of its own); the input gradient
    // applies the mask as it packs gout.
    const bool bias_grad = has_bias && n.needs(2);
    Tensor db = bias_grad ? Tensor::empty({O}) : Tensor();
    const uint16_t* relu_mask = mask_of(mask);
    if (n.needs(1)) {
      Tensor dw_perm = Tensor::empty({O, K});
      detail::conv2d_nhwc_backward_weight(
          s, gout.data<float>(), keep_x.defined() ? keep_x.data<float>() : nullptr,
          dw_perm.data<float>(), detail::Layout::kNhwc,
          keep_col.defined() ? keep_col.data<float>() : nullptr,
          {relu_mask, bias_grad ? db.data<float>() : nullptr});
      write_grad<float>(n, 1, sw, [&](float* dw, bool acc) {
        permute_weight(dw_perm.data<float>(), dw, O, C, KK, true, acc);
      });
    } else if (bias_grad) {
      detail::conv2d_nhwc_bias_grad(M, O, gout.data<float>(), relu_mask, db.data<float>());
    }
    if (bias_grad) {
      write_grad<float>(n, 2, Shape{O}, [&](float* d, bool acc) {
        const float* v = db.data<float>();
        for (int64_t o = 0; o < O; ++o) d[o] = acc ? d[o] + v[o] : v[o];
      });
    }
    if (n.needs(0)) {
      Tensor dx = Tensor::empty(sx);
      detail::conv2d_nhwc_backward_input(s, gout.data<float>(), keep_w.data<float>(),
                                         dx.data<float>(), detail::Layout::kNhwc, relu_mask);
      n.add_grad(0, dx);
    }
  });
}

}  // namespace histpol::ag
