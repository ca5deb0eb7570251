// Direct float32 convolution on NCHW tensors, as implicit GEMMs: the GEMM's packing routines
// read the image and the NCHW gradients in place (im2col happens inside the L1/L2-sized packed
// panels), so no im2col matrix, col2im matrix or layout transpose exists in memory. ops_conv.cpp
// uses it for float32 when the GEMM kernel is built (AVX-512), and im2col + GEMM otherwise.
#pragma once

#include <cstdint>

namespace histpol::ag::detail {

// x [N, C, H, W], weight [O, C, KH, KW], y [N, O, OH, OW].
struct ConvShape {
  int64_t N, C, H, W;
  int64_t O, KH, KW;
  int64_t SH, SW, PH, PW;
  int64_t OH, OW;
};

// Which float32 path conv2d takes. kAuto: the direct kernels for layers with few (c, kh, kw)
// columns (an RGB stem, where they are measured faster), im2col + GEMM for the rest.
// HISTPOL_CONV=im2col|direct|auto sets the initial value; tests and benchmarks switch it.
enum class ConvPath { kIm2col, kAuto, kDirect };
void set_conv_path(ConvPath path);
// True when conv2d should run the direct kernels for a weight with k = C * KH * KW columns
// (always false without the AVX-512 GEMM kernel).
bool use_direct_conv(int64_t k);

// y = conv(x, w) + bias (bias may be null). Each output sums its (c, kh, kw) terms in a fixed
// order, so results do not depend on the thread count.
void conv2d_direct_forward(const ConvShape& s, const float* x, const float* w, const float* bias,
                           float* y);
// dx = the input gradient for output gradient gy (dx overwritten).
void conv2d_direct_backward_input(const ConvShape& s, const float* gy, const float* w, float* dx);
// dw (+)= the weight gradient, in the weight's [O, C, KH, KW] layout.
void conv2d_direct_backward_weight(const ConvShape& s, const float* gy, const float* x, float* dw,
                                   bool accumulate);

}  // namespace histpol::ag::detail
