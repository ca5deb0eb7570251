// float32 convolutions as implicit GEMMs, in two layouts. The direct kernels work on the NCHW
// tensors: the GEMM's packing routines read the image and the NCHW gradients in place (im2col
// happens inside the L1/L2-sized packed panels), so no im2col matrix, col2im matrix or layout
// transpose exists in memory. The NHWC kernels (below) gather the im2col rows from a
// channels-last copy of the image instead. ops_conv.cpp uses them for float32 when the GEMM
// kernel is built (AVX-512), and im2col + GEMM otherwise.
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
// columns (an RGB stem, where they are measured faster), the NHWC implicit GEMM for the rest.
// kIm2col is the reference (NHWC im2col matrix + GEMM, also the float64 path).
// HISTPOL_CONV=im2col|direct|nhwc|auto sets the initial value; tests and benchmarks switch it.
enum class ConvPath { kIm2col, kAuto, kDirect, kNhwc };
void set_conv_path(ConvPath path);
// True when conv2d should run the direct kernels for a weight with k = C * KH * KW columns
// (always false without the AVX-512 GEMM kernel).
bool use_direct_conv(int64_t k);
// True when conv2d should run the NHWC implicit GEMM (conv2d_nhwc_* below) instead.
bool use_nhwc_conv(int64_t k);
// True when conv2d_channels_last runs the NHWC kernels (the AVX-512 GEMM is built and the path
// is not kIm2col); otherwise it runs its reference composition through conv2d.
bool use_channels_last_conv();

// y = conv(x, w) + bias (bias may be null). Each output sums its (c, kh, kw) terms in a fixed
// order, so results do not depend on the thread count.
void conv2d_direct_forward(const ConvShape& s, const float* x, const float* w, const float* bias,
                           float* y);
// dx = the input gradient for output gradient gy (dx overwritten).
void conv2d_direct_backward_input(const ConvShape& s, const float* gy, const float* w, float* dx);
// dw (+)= the weight gradient, in the weight's [O, C, KH, KW] layout.
void conv2d_direct_backward_weight(const ConvShape& s, const float* gy, const float* x, float* dw,
                                   bool accumulate);

// The NHWC implicit GEMM (conv_nhwc.cpp), for layers with many input channels: the same
// products as im2col + GEMM, with the im2col rows gathered straight from the channels-last
// image into the GEMM's packed panels (C-long contiguous runs per tap), so neither the im2col
// matrix nor its col2im adjoint exists in memory. x and dx are [N, H, W, C]; w is the weight
// permuted to [O, KH, KW, C] (k order (kh, kw, c)); y and gy are NCHW [N, O, OH, OW], or NHWC
// [N, OH, OW, O] (Layout::kNhwc: conv2d_channels_last, where the GEMM's [pixels, O] result is the
// output itself and nothing crosses layouts).
enum class Layout { kNchw, kNhwc };
// y = the convolution + bias (bias may be null), then max(y, 0) when relu. Bit-identical to the
// im2col path (same k order and blocks, same bias add) wherever its GEMM splits C rather than k.
// col: null, or for a layer with few channels (conv2d_nhwc_col_width > 0: C < 16, an RGB stem)
// M x col_width floats that receive the im2col matrix, rows zero-padded. The forward writes it
// block by block and multiplies each block in place while it is in L2 (taps of 3 floats are too
// short to gather into panels); the weight gradient reuses it.
// relu_mask (NHWC with relu only; may be null): receives the ReLU's mask, bit o % 16 of word
// [m * relu_mask_words(O) + o / 16] set where y[m, o] > 0: a 32nd of y for the backward to read.
void conv2d_nhwc_forward(const ConvShape& s, const float* x, const float* w, const float* bias,
                         float* y, Layout y_layout = Layout::kNchw, bool relu = false,
                         float* col = nullptr, uint16_t* relu_mask = nullptr);
constexpr int64_t relu_mask_words(int64_t O) { return (O + 15) / 16; }
// The row width of that matrix (K rounded up to whole 32-wide panels), or 0 when the layer
// gathers straight into the GEMM's panels (C >= 16).
int64_t conv2d_nhwc_col_width(const ConvShape& s);
// dx = the input gradient (overwritten).
// relu_mask (NHWC gy only; may be null): the forward's ReLU mask, applied to gy as it is packed.
void conv2d_nhwc_backward_input(const ConvShape& s, const float* gy, const float* w, float* dx,
                                Layout gy_layout = Layout::kNchw,
                                const uint16_t* relu_mask = nullptr);
// dw [O, K] = the weight gradient in w's permuted layout (overwritten). Samples are summed in
// fixed chunks, added in chunk order, so the result does not depend on the thread count.
// What the weight gradient computes on its way through an NHWC gy, which it reads exactly once:
// gy masked by relu_mask (the forward's ReLU mask; null: unmasked) is what it multiplies, and
// bias_grad (may be null) receives its sum over pixels, summed in fixed 256-pixel blocks added
// in order (thread-count independent).
struct OutputGradFusion {
  const uint16_t* relu_mask = nullptr;
  float* bias_grad = nullptr;
};
// col: the forward's im2col matrix when it wrote one (then x is not read), else null.
void conv2d_nhwc_backward_weight(const ConvShape& s, const float* gy, const float* x, float* dw,
                                 Layout gy_layout = Layout::kNchw, const float* col = nullptr,
                                 const OutputGradFusion& fusion = {});
// db[o] = the sum over m of gy[m, o] masked by relu_mask (null: unmasked), for an NHWC gy
// [M, O] (a layer with no weight gradient to ride on), in the same fixed blocks and order.
void conv2d_nhwc_bias_grad(int64_t M, int64_t O, const float* gy, const uint16_t* relu_mask,
                           float* db);

}  // namespace histpol::ag::detail
