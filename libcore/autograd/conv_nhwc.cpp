// The NHWC implicit-GEMM convolution of conv_kernel.hpp. With M = N * OH * OW output pixels and
// K = KH * KW * C columns in (kh, kw, c) order:
//   forward   Y[M, O]  = X[M, K] . W^T[K, O]       (X: the implicit im2col of the NHWC image)
//   input     dX[M, K] = G[M, O] . W[O, K]         (slab by slab, each added back at once)
//   weight    dW[O, K] = G^T[O, M] . X[M, K]       (fixed chunks of samples)
// Row m of X is C-long runs of the image, one per tap, so the packers copy contiguous memory
// (a memcpy per 32 columns in the weight gradient) instead of gathering strided pixels. Y is
// transposed into the NCHW output block by block while it is in L2, and G is packed straight
// from the NCHW output gradient (MR pixels of a channel plane are contiguous), so neither
// crosses layouts in memory.
#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <vector>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "libcore/autograd/conv_kernel.hpp"
#include "libcore/autograd/gemm_kernel.hpp"
#include "libcore/autograd/parallel.hpp"
#include "libcore/autograd/simd_transpose.hpp"
#include "libcore/autograd/tensor.hpp"

namespace histpol::ag::detail {

#if defined(__AVX512F__)

namespace {

constexpr int64_t kMR = kSgemmMR, kNR = kSgemmNR;
// Fewer channels than this (an RGB stem): a tap is too short a run for the gathering packers,
// and the forward writes the im2col matrix instead (conv2d_nhwc_col_width).
constexpr int64_t kSmallC = 16;

// A per-thread scratch buffer that only grows (allocation-free in the steady state).
template <class T>
T* grow(std::vector<T>& v, int64_t count) {
  if (static_cast<int64_t>(v.size()) < count) v.resize(static_cast<size_t>(count));
  return v.data();
}

// count zeros, read in place of a tap that falls in the padding.
const float* zeros(int64_t count) {
  thread_local std::vector<float> z;
  return grow(z, count);  // resize value-initialises: the buffer is all zeros
}

// Where output pixel m's taps start: the image offset of tap (0, 0) and its input (h, w).
struct Origin {
  int64_t n, h, w;
};
// The origins of consecutive output pixels from m on, without a division per pixel (three
// 64-bit divisions a pixel were a few % of a CNN step).
struct OriginCursor {
  OriginCursor(const ConvShape& s, int64_t m) : s_(s) {
    const int64_t P = s.OH * s.OW, pix = m % P;
    n_ = m / P, oh_ = pix / s.OW, ow_ = pix % s.OW;
  }
  Origin get() const { return {n_, oh_ * s_.SH - s_.PH, ow_ * s_.SW - s_.PW}; }
  void next() {
    if (++ow_ < s_.OW) return;
    ow_ = 0;
    if (++oh_ < s_.OH) return;
    oh_ = 0, ++n_;
  }

 private:
  const ConvShape& s_;
  int64_t n_, oh_, ow_;
};
// The C channels that tap (kh, kw) of a pixel reads, or null in the padding.
inline const float* tap_ptr(const ConvShape& s, const float* x, const Origin& o, int64_t kh,
                            int64_t kw) {
  const int64_t h = o.h + kh, w = o.w + kw;
  if (h < 0 || h >= s.H || w < 0 || w >= s.W) return nullptr;
  return x + ((o.n * s.H + h) * s.W + w) * s.C;
}

// d[q * 12 + r] = rows[r][p + q] for r < 12, q < 16: one 16 x 16 register transpose (rows 12-15
// are zeros).
inline void transpose_12x16(const float* const* rows, int64_t p, float* d) {
  __m512 r[16];
  for (int i = 0; i < 12; ++i) r[i] = _mm512_loadu_ps(rows[i] + p);
  for (int i = 12; i < 16; ++i) r[i] = _mm512_setzero_ps();
  transpose16_in_registers(r);
  // Each full store spills 4 zeros into the next step's slot, which the next store overwrites.
  for (int q = 0; q < 15; ++q) _mm512_storeu_ps(d + q * 12, r[q]);
  _mm512_mask_storeu_ps(d + 15 * 12, 0x0FFF, r[15]);
}

// d[p * width + r] = rows[r][p] for r < nrows, p < len: full 12-row panels 16 k steps at a time
// through AVX-512 registers, the rest 4 x 4 through SSE.
void transpose_rows(const float* const* rows, int64_t nrows, int64_t len, float* d,
                    int64_t width) {
  int64_t p0 = 0;
  if (nrows == 12 && width == 12) {
    for (; p0 + 16 <= len; p0 += 16) transpose_12x16(rows, p0, d + p0 * 12);
    if (p0 == len) return;
  }
  const int64_t r4 = nrows / 4 * 4, p4 = p0 + (len - p0) / 4 * 4;
  for (int64_t r = 0; r < r4; r += 4) {
    const float *s0 = rows[r], *s1 = rows[r + 1], *s2 = rows[r + 2], *s3 = rows[r + 3];
    int64_t p = p0;
    for (; p < p4; p += 4) {
      __m128 x0 = _mm_loadu_ps(s0 + p), x1 = _mm_loadu_ps(s1 + p);
      __m128 x2 = _mm_loadu_ps(s2 + p), x3 = _mm_loadu_ps(s3 + p);
      _MM_TRANSPOSE4_PS(x0, x1, x2, x3);
      _mm_storeu_ps(d + p * width + r, x0);
      _mm_storeu_ps(d + (p + 1) * width + r, x1);
      _mm_storeu_ps(d + (p + 2) * width + r, x2);
      _mm_storeu_ps(d + (p + 3) * width + r, x3);
    }
    for (; p < len; ++p) {
      d[p * width + r] = s0[p], d[p * width + r + 1] = s1[p];
      d[p * width + r + 2] = s2[p], d[p * width + r + 3] = s3[p];
    }
  }
  for (int64_t r = r4; r < nrows; ++r) {
    for (int64_t p = p0; p < len; ++p) d[p * width + r] = rows[r][p];
  }
}

// dst[c * ld_dst + r] = src[r * ld_src + c] (+ add[c]) for r < rows, c < cols: 4 x 4 blocks
// through SSE registers.
void transpose_add(const float* src, int64_t rows, int64_t cols, int64_t ld_src, float* dst,
                   int64_t ld_dst, const float* add) {
  const int64_t r4 = rows / 4 * 4, c4 = cols / 4 * 4;
  for (int64_t c = 0; c < c4; c += 4) {
    const __m128 a = add ? _mm_loadu_ps(add + c) : _mm_setzero_ps();
    const __m128 a0 = _mm_shuffle_ps(a, a, 0x00), a1 = _mm_shuffle_ps(a, a, 0x55);
    const __m128 a2 = _mm_shuffle_ps(a, a, 0xAA), a3 = _mm_shuffle_ps(a, a, 0xFF);
    float* d = dst + c * ld_dst;
    int64_t r = 0;
    for (; r < r4; r += 4) {
      const float* s0 = src + r * ld_src + c;
      __m128 x0 = _mm_loadu_ps(s0), x1 = _mm_loadu_ps(s0 + ld_src);
      __m128 x2 = _mm_loadu_ps(s0 + 2 * ld_src), x3 = _mm_loadu_ps(s0 + 3 * ld_src);
      _MM_TRANSPOSE4_PS(x0, x1, x2, x3);
      _mm_storeu_ps(d + r, _mm_add_ps(x0, a0));
      _mm_storeu_ps(d + ld_dst + r, _mm_add_ps(x1, a1));
      _mm_storeu_ps(d + 2 * ld_dst + r, _mm_add_ps(x2, a2));
      _mm_storeu_ps(d + 3 * ld_dst + r, _mm_add_ps(x3, a3));
    }
    for (; r < rows; ++r) {
      for (int64_t i = 0; i < 4; ++i) {
        d[i * ld_dst + r] = src[r * ld_src + c + i] + (add ? add[c + i] : 0.f);
      }
    }
  }
  for (int64_t c = c4; c < cols; ++c) {
    const float a = add ? add[c] : 0.f;
    for (int64_t r = 0; r < rows; ++r) dst[c * ld_dst + r] = src[r * ld_src + c] + a;
  }
}

// d[i] = src[i] for i < count <= 16, through one masked register.
inline void copy_short(const float* src, int64_t count, float* d) {
  const auto m = static_cast<__mmask16>((1u << count) - 1u);
  _mm512_mask_storeu_ps(d, m, _mm512_maskz_loadu_ps(m, src));
}

// d[k] = count floats from src, 16 at a time through (masked) registers: no libc call for the
// short runs the packers copy.
inline void copy_floats(const float* src, int64_t count, float* d) {
  int64_t i = 0;
  for (; i + 16 <= count; i += 16) _mm512_storeu_ps(d + i, _mm512_loadu_ps(src + i));
  if (i < count) copy_short(src + i, count - i, d + i);
}

// d[k - k0] = X[pixel, k] for k in [k0, k1): the pixel's taps in one kernel row (kh) are
// adjacent pixels of one image row, so a run of in-bounds taps is one contiguous copy (all 27
// columns of an RGB 3 x 3 stem are three 9-float copies).
inline void copy_x_columns(const ConvShape& s, const float* x, const Origin& o, int64_t k0,
                           int64_t k1, float* d) {
  const int64_t C = s.C, row = s.KW * C;
  const int64_t kw_lo = std::clamp<int64_t>(-o.w, 0, s.KW);
  const int64_t kw_hi = std::clamp<int64_t>(s.W - o.w, kw_lo, s.KW);
  for (int64_t k = k0; k < k1;) {
    const int64_t kh = k / row, end = std::min(k1, (kh + 1) * row);
    const int64_t h = o.h + kh;
    if (h < 0 || h >= s.H) {
      std::fill(d + (k - k0), d + (end - k0), 0.f);
      k = end;
      continue;
    }
    // Columns of this kernel row: [0, kw_lo * C) and [kw_hi * C, row) are padding.
    const int64_t lo = kh * row + kw_lo * C, hi = kh * row + kw_hi * C;
    const int64_t z0 = std::min(end, std::max(k, lo));
    std::fill(d + (k - k0), d + (z0 - k0), 0.f);
    const int64_t c1 = std::min(end, hi);
    if (c1 > z0) {
      const float* src = x + ((o.n * s.H + h) * s.W + o.w) * C + (z0 - kh * row);
      copy_floats(src, c1 - z0, d + (z0 - k0));
    }
    std::fill(d + (std::max(z0, c1) - k0), d + (end - k0), 0.f);
    k = end;
  }
}

// row[0, width) = the im2col row of the pixel at o (width >= K, zero past K): one contiguous
// copy per kernel row, of its in-bounds taps.
inline void im2col_row(const ConvShape& s, const float* x, const Origin& o, float* row,
                       int64_t width) {
  for (int64_t k = 0; k < width; k += 16) _mm512_storeu_ps(row + k, _mm512_setzero_ps());
  const int64_t C = s.C, run = s.KW * C;
  const int64_t lo = std::clamp<int64_t>(-o.w, 0, s.KW) * C;
  const int64_t hi = std::clamp<int64_t>(s.W - o.w, lo / C, s.KW) * C;
  if (hi <= lo) return;
  for (int64_t kh = 0; kh < s.KH; ++kh) {
    const int64_t h = o.h + kh;
    if (h < 0 || h >= s.H) continue;
    copy_floats(x + ((o.n * s.H + h) * s.W + o.w) * C + lo, hi - lo, row + kh * run + lo);
  }
}

// Rows [m0, m0 + count) and k range [p0, p0 + kc) of the implicit X into MR-tall panels (the
// PanelPacker layout of gemm_kernel.hpp; a short last panel's missing rows are not written).
void pack_x_rows(const ConvShape& s, const float* x, int64_t m0, int64_t count, int64_t p0,
                 int64_t kc, float* dst) {
  const float* zero = zeros(s.C);
  for (int64_t ir = 0; ir < count; ir += kMR) {
    const int64_t mr = std::min(kMR, count - ir);
    Origin org[kMR];
    OriginCursor cur(s, m0 + ir);
    for (int64_t i = 0; i < mr; ++i, cur.next()) org[i] = cur.get();
    float* d = dst + ir * kc;
    for (int64_t p = p0; p < p0 + kc;) {
      const int64_t tap = p / s.C, c0 = p % s.C, len = std::min(s.C - c0, p0 + kc - p);
      const int64_t kh = tap / s.KW, kw = tap % s.KW;
      const float* rows[kMR];
      for (int64_t i = 0; i < mr; ++i) {
        const float* t = tap_ptr(s, x, org[i], kh, kw);
        rows[i] = t ? t + c0 : zero;
      }
      transpose_rows(rows, mr, len, d + (p - p0) * kMR, kMR);
      p += len;
    }
  }
}

// The weight as a product's op(B) [k, n], packed once, whole (pack_b_all, in parallel).
Tensor pack_weight(bool trans_b, const float* w, int64_t ldb, int64_t n, int64_t k) {
  Tensor packed = Tensor::empty({packed_b_floats(n, k)});
  float* pb = packed.data<float>();
  const int64_t kblocks = (k + kSgemmKBlock - 1) / kSgemmKBlock;
  parallel_for(kblocks, 1, [&](int64_t lo, int64_t hi) { pack_b_all(trans_b, w, ldb, n, k, lo, hi, pb); });
  return packed;
}

// rows x O block of y (row stride O) += bias, then max(., 0) when relu: in place, in L2. mask
// (may be null) receives relu_mask_words(O) words per row, bit set where the result is > 0.
void bias_relu(float* y, int64_t rows, int64_t O, const float* bias, bool relu, uint16_t* mask) {
  if (bias == nullptr && !relu) return;
  const __m512 zero = _mm512_setzero_ps();
  const int64_t words = relu_mask_words(O);
  for (int64_t r = 0; r < rows; ++r) {
    float* row = y + r * O;
    for (int64_t o = 0; o < O; o += 16) {
      const auto m = static_cast<__mmask16>(O - o >= 16 ? 0xFFFFu : (1u << (O - o)) - 1u);
      __m512 v = _mm512_maskz_loadu_ps(m, row + o);
      if (bias) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(m, bias + o));
      if (relu) v = _mm512_max_ps(v, zero);
      if (mask) mask[r * words + o / 16] = _mm512_mask_cmp_ps_mask(m, v, zero, _CMP_GT_OQ);
      _mm512_mask_storeu_ps(row + o, m, v);
    }
  }
}

// The mask bits of row m for channels [o, o + 16).
inline __mmask16 mask_bits(const uint16_t* mask, int64_t words, int64_t m, int64_t o) {
  return mask ? static_cast<__mmask16>(mask[m * words + o / 16]) : static_cast<__mmask16>(0xFFFFu);
}

}  // namespace

int64_t conv2d_nhwc_col_width(const ConvShape& s) {
  if (s.C >= kSmallC) return 0;
  return (s.C * s.KH * s.KW + kNR - 1) / kNR * kNR;
}

void conv2d_nhwc_forward(const ConvShape& s, const float* x, const float* w, const float* bias,
                         float* y, Layout y_layout, bool relu, float* col,
                         uint16_t* relu_mask) {
  const int64_t K = s.C * s.KH * s.KW, P = s.OH * s.OW, M = s.N * P, O = s.O;
  const int64_t kcol = conv2d_nhwc_col_width(s);
  // B = W^T [K, O]: w is stored [O, K].
  const Tensor packed_w = pack_weight(true, w, K, O, K);
  const float* pw = packed_w.data<float>();
  count_gemm_flops(2 * M * O * K);
  // Row blocks of two A blocks (kMC = 144 rows): how C is split never changes its values. Each
  // block's [rows, O] result is still in L2 when the epilogue (the transpose into the NCHW
  // output, or the bias and ReLU in place) reads it.
  constexpr int64_t kRows = 288;
  const int64_t blocks = (M + kRows - 1) / kRows;
  parallel_for(blocks, 1, [&](int64_t b0, int64_t b1) {
    thread_local std::vector<float> block_buf;
    float* out = y_layout == Layout::kNhwc ? nullptr : grow(block_buf, kRows * O);
    for (int64_t blk = b0; blk < b1; ++blk) {
      const int64_t m0 = blk * kRows, rows = std::min(kRows, M - m0);
      float* dst = y_layout == Layout::kNhwc ? y + m0 * O : out;
      if (col) {
        // Few channels: the block's im2col rows (kcol wide, zero-padded), written just before
        // the GEMM reads them from L2, in place (few output columns: no packed copy of A).
        float* rows_of = col + m0 * kcol;
        OriginCursor cur(s, m0);
        for (int64_t r = 0; r < rows; ++r, cur.next()) im2col_row(s, x, cur.get(), rows_of + r * kcol, kcol);
        sgemm_prepacked(false, rows, O, K, rows_of, kcol, pw, dst, O, false);
      } else {
        auto pack = [&](int64_t first, int64_t count, int64_t p0, int64_t kc, float* d) {
          pack_x_rows(s, x, m0 + first, count, p0, kc, d);
        };
        sgemm_prepacked_b(rows, O, K, pack, pw, dst, O, false);
      }
      if (y_layout == Layout::kNhwc) {
        bias_relu(dst, rows, O, bias, relu,
                  relu_mask ? relu_mask + m0 * relu_mask_words(O) : nullptr);
        continue;
      }
      if (relu) bias_relu(out, rows, O, bias, true, nullptr);
      for (int64_t r = 0; r < rows;) {  // one run of rows per sample
        const int64_t n = (m0 + r) / P, pix = (m0 + r) % P, len = std::min(P - pix, rows - r);
        transpose_add(out + r * O, len, O, O, y + n * O * P + pix, P, relu ? nullptr : bias);
        r += len;
      }
    }
  });
}

void conv2d_nhwc_backward_input(const ConvShape& s, const float* gy, const float* w, float* dx,
                                Layout gy_layout, const uint16_t* relu_mask) {
  const int64_t K = s.C * s.KH * s.KW, P = s.OH * s.OW, O = s.O, C = s.C;
  // B = W [O, K], stored as is.
  const Tensor packed_w = pack_weight(false, w, K, K, O);
  const float* pw = packed_w.data<float>();
  count_gemm_flops(2 * s.N * P * O * K);
  // Rows per slab: the [rows, K] slab of dX stays in L2 for the col2im that follows.
  const int64_t slab_rows = std::clamp<int64_t>((1 << 16) / K / kMR * kMR, kMR, 4 * kMR);
  // By sample: samples' input pixels are disjoint, so the adds cannot race, and each pixel's
  // adds come in the same (row, tap) order whatever the thread count.
  parallel_for(s.N, 1, [&](int64_t n0, int64_t n1) {
    thread_local std::vector<float> slab_buf;
    float* slab = grow(slab_buf, slab_rows * K);
    for (int64_t n = n0; n < n1; ++n) {
      float* dxn = dx + n * s.H * s.W * C;
      std::fill_n(dxn, s.H * s.W * C, 0.f);
      for (int64_t r0 = 0; r0 < P; r0 += slab_rows) {
        const int64_t rows = std::min(slab_rows, P - r0);
        // A = G: rows the slab's pixels, k the output channels; MR pixels of one channel
        // plane are contiguous in gy; in an NHWC gy each pixel's O channels are.
        auto pack_g = [&](int64_t first, int64_t count, int64_t p0, int64_t kc, float* dst) {
          for (int64_t ir = 0; ir < count; ir += kMR) {
            const int64_t mr = std::min(kMR, count - ir);
            float* d = dst + ir * kc;
            if (gy_layout == Layout::kNhwc && relu_mask == nullptr) {
              pack_transposed(gy + (n * P + r0 + first + ir) * O + p0, O, mr, kc, d, kMR);
              continue;
            }
            if (gy_layout == Layout::kNhwc) {  // masked rows into L1 first, then transposed
              thread_local std::vector<float> rows_buf;  // sized once for any k block
              float* tmp = grow(rows_buf, kMR * (kSgemmKBlock + 16));
              const int64_t words = relu_mask_words(O);
              for (int64_t i = 0; i < mr; ++i) {
                const int64_t m = n * P + r0 + first + ir + i;
                const float* g = gy + m * O + p0;
                for (int64_t c = 0; c < kc; c += 16) {  // p0 is a multiple of 16 (k blocks)
                  const auto lanes = static_cast<__mmask16>(kc - c >= 16 ? 0xFFFFu : (1u << (kc - c)) - 1u);
                  const __mmask16 keep = lanes & mask_bits(relu_mask, words, m, p0 + c);
                  _mm512_storeu_ps(tmp + i * kc + c, _mm512_maskz_loadu_ps(keep, g + c));
                }
              }
              pack_transposed(tmp, kc, mr, kc, d, kMR);
              continue;
            }
            const float* src = gy + (n * O + p0) * P + r0 + first + ir;
            for (int64_t p = 0; p < kc; ++p, src += P, d += kMR) copy_short(src, mr, d);
          }
        };
        sgemm_prepacked_b(rows, K, O, pack_g, pw, slab, K, false);
        OriginCursor cur(s, n * P + r0);
        for (int64_t r = 0; r < rows; ++r, cur.next()) {
          const Origin org = cur.get();
          const float* src = slab + r * K;
          for (int64_t kh = 0; kh < s.KH; ++kh) {
            for (int64_t kw = 0; kw < s.KW; ++kw, src += C) {
              const int64_t h = org.h + kh, wi = org.w + kw;
              if (h < 0 || h >= s.H || wi < 0 || wi >= s.W) continue;
              float* d = dxn + (h * s.W + wi) * C;
              for (int64_t c = 0; c < C; c += 16) {
                const auto m = static_cast<__mmask16>(C - c >= 16 ? 0xFFFFu : (1u << (C - c)) - 1u);
                _mm512_mask_storeu_ps(d + c, m, _mm512_add_ps(_mm512_maskz_loadu_ps(m, d + c),
                                                              _mm512_maskz_loadu_ps(m, src + c)));
              }
            }
          }
        }
      }
    }
  });
}

void conv2d_nhwc_backward_weight(const ConvShape& s, const float* gy, const float* x, float* dw,
                                 Layout gy_layout, const float* col,
                                 const OutputGradFusion& fusion) {
  const int64_t K = s.C * s.KH * s.KW, P = s.OH * s.OW, M = s.N * P, O = s.O;
  const int64_t kcol = conv2d_nhwc_col_width(s);
  const int64_t mpad = (O + kMR - 1) / kMR * kMR;
  count_gemm_flops(2 * O * K * M);
  const bool fused = gy_layout == Layout::kNhwc && (fusion.relu_mask || fusion.bias_grad);
  const int64_t words = relu_mask_words(O);
  const int64_t kblocks = (M + kSgemmKBlock - 1) / kSgemmKBlock;
  Tensor bias_partial = fusion.bias_grad ? Tensor::empty({kblocks, O}) : Tensor();
  float* bias_pp = fusion.bias_grad ? bias_partial.data<float>() : nullptr;
  // One k block of A (pixels [q, q + kc), every output channel) from an NHWC gy: each pixel's
  // O channels are masked, summed into the block's bias partial and spread over the MR-row
  // panels, in one pass.
  auto pack_g_fused = [&](int64_t q, int64_t kc, float* dst) {
    // Sized for up to 512 channels at once: a helper thread that first meets a wider layer
    // late must not allocate in the steady state.
    thread_local std::vector<float> buf;
    float* row = grow(buf, 2 * (std::max<int64_t>(O, 512) + 16));
    float* acc = row + O + 16;
    std::fill_n(acc, O, 0.f);
    for (int64_t p = 0; p < kc; ++p) {
      const float* g = gy + (q + p) * O;
      for (int64_t o = 0; o < O; o += 16) {
        const auto m = static_cast<__mmask16>(O - o >= 16 ? 0xFFFFu : (1u << (O - o)) - 1u);
        const __m512 v = _mm512_maskz_loadu_ps(m & mask_bits(fusion.relu_mask, words, q + p, o), g + o);
        _mm512_storeu_ps(row + o, v);
        _mm512_storeu_ps(acc + o, _mm512_add_ps(_mm512_loadu_ps(acc + o), v));
      }
      // Full 16-lane stores: the 4 lanes past a panel row land in the next pixel's slot, which
      // its own store overwrites; only a panel's last pixel stores through a mask.
      for (int64_t ir = 0; ir < O; ir += kMR) {
        float* d = dst + ir * kc + p * kMR;
        if (p + 1 < kc) {
          _mm512_storeu_ps(d, _mm512_loadu_ps(row + ir));
        } else {
          copy_short(row + ir, std::min(kMR, O - ir), d);
        }
      }
    }
    if (bias_pp) std::copy_n(acc, O, bias_pp + q / kSgemmKBlock * O);
  };
  // A = G^T: rows o, k the pixels [q0 + p0, q0 + p0 + kc); a transposing copy of gy's channel
  // planes, sample by sample, or (NHWC gy) MR contiguous channels of each pixel.
  auto pack_g = [&](int64_t q0, int64_t first, int64_t count, int64_t p0, int64_t kc,
                    float* dst) {
    for (int64_t ir = 0; ir < count; ir += kMR) {
      const int64_t mr = std::min(kMR, count - ir);
      if (gy_layout == Layout::kNhwc) {
        const float* src = gy + (q0 + p0) * O + first + ir;
        float* d = dst + ir * kc;
        for (int64_t p = 0; p < kc; ++p, src += O, d += kMR) copy_short(src, mr, d);
        continue;
      }
      for (int64_t p = 0; p < kc;) {
        const int64_t q = q0 + p0 + p, n = q / P, pix = q % P, len = std::min(P - pix, kc - p);
        pack_transposed(gy + (n * O + first + ir) * P + pix, P, mr, len, dst + ir * kc + p * kMR,
                        kMR);
        p += len;
      }
    }
  };
  // A for pixels [q0, q0 + pixels), whole, in pack_a_all's layout (k block by k block).
  auto prepack_g = [&](int64_t q0, int64_t pixels, int64_t blk0, int64_t blk1, float* packed) {
    for (int64_t blk = blk0; blk < blk1; ++blk) {
      const int64_t pc = blk * kSgemmKBlock, kc = std::min(kSgemmKBlock, pixels - pc);
      if (fused) {
        pack_g_fused(q0 + pc, kc, packed + pc * mpad);
      } else {
        pack_g(q0, 0, O, pc, kc, packed + pc * mpad);
      }
    }
  };
  // B = X: rows the pixels, columns (kh, kw, c) from k0 on, copied as contiguous runs.
  auto pack_x = [&](int64_t q0, int64_t k0, int64_t first, int64_t count, int64_t p0, int64_t kc,
                    float* dst) {
    if (col) {  // rows of the forward's im2col matrix, zero-padded to whole panels
      for (int64_t jr = 0; jr < count; jr += kNR) {
        const float* src = col + (q0 + p0) * kcol + k0 + first + jr;
        float* d = dst + jr * kc;
        for (int64_t p = 0; p < kc; ++p, d += kNR, src += kcol) {
          _mm512_storeu_ps(d, _mm512_loadu_ps(src));
          _mm512_storeu_ps(d + 16, _mm512_loadu_ps(src + 16));
        }
      }
      return;
    }
    thread_local std::vector<Origin> org_buf;
    Origin* org = grow(org_buf, kc);
    OriginCursor cur(s, q0 + p0);
    for (int64_t p = 0; p < kc; ++p, cur.next()) org[p] = cur.get();
    for (int64_t jr = 0; jr < count; jr += kNR) {
      const int64_t j0 = k0 + first + jr, nr = std::min(kNR, count - jr);
      float* d = dst + jr * kc;
      if (j0 % s.C + nr <= s.C) {  // the panel's columns are channels of one tap
        const int64_t tap = j0 / s.C, c0 = j0 % s.C, kh = tap / s.KW, kw = tap % s.KW;
        for (int64_t p = 0; p < kc; ++p, d += kNR) {
          const float* t = tap_ptr(s, x, org[p], kh, kw);
          _mm512_storeu_ps(d, _mm512_setzero_ps());
          _mm512_storeu_ps(d + 16, _mm512_setzero_ps());
          if (t) copy_floats(t + c0, nr, d);
        }
        continue;
      }
      for (int64_t p = 0; p < kc; ++p, d += kNR) {
        copy_x_columns(s, x, org[p], j0, j0 + nr, d);
        std::fill(d + nr, d + kNR, 0.f);
      }
    }
  };
  // dW[:, k0 : k0 + nk] over pixels [q0, q0 + pixels) from a prepacked A.
  auto product = [&](int64_t q0, int64_t pixels, const float* packed_g, int64_t k0, int64_t nk,
                     float* out) {
    auto pack_slab = [&](int64_t first, int64_t count, int64_t p0, int64_t kc, float* dst) {
      pack_x(q0, k0, first, count, p0, kc, dst);
    };
    sgemm_panels(O, nk, pixels, packed_g, nullptr, pack_slab, out + k0, K, false);
  };
  auto finish_bias = [&] {
    if (!bias_pp) return;
    for (int64_t o = 0; o < O; ++o) {
      float v = 0.f;
      for (int64_t b = 0; b < kblocks; ++b) v += bias_pp[b * O + o];
      fusion.bias_grad[o] = v;
    }
  };
  if (M < 4 * std::max(O, K)) {
    // A short reduction (deep layers, few pixels): one product, split by column slabs of 64
    // (each summed over all pixels, so the split never changes a value), A packed once.
    Tensor packed = Tensor::empty({mpad * M});
    float* pg = packed.data<float>();
    parallel_for((M + kSgemmKBlock - 1) / kSgemmKBlock, 1,
                 [&](int64_t b0, int64_t b1) { prepack_g(0, M, b0, b1, pg); });
    constexpr int64_t kSlab = 64;
    parallel_for((K + kSlab - 1) / kSlab, 1, [&](int64_t s0, int64_t s1) {
      for (int64_t sl = s0; sl < s1; ++sl) {
        product(0, M, pg, sl * kSlab, std::min(kSlab, K - sl * kSlab), dw);
      }
    });
    finish_bias();
    return;
  }
  // A long reduction: fixed chunks of whole k blocks of pixels (a shape-only choice), each with
  // a private partial product, added in chunk order, so the summation order does not depend on
  // the thread count.
  const int64_t chunk = std::max(kSgemmKBlock, ((M + 7) / 8 + kSgemmKBlock - 1) / kSgemmKBlock *
                                                   kSgemmKBlock);
  const int64_t chunks = (M + chunk - 1) / chunk;
  // Column slabs of at most 512: a k block of B (256 x 512 floats) stays in L2.
  const int64_t nslabs = (K + 511) / 512, slab = ((K + nslabs - 1) / nslabs + kNR - 1) / kNR * kNR;
  Tensor partial = Tensor::empty({chunks, O, K});
  float* pp = partial.data<float>();
  parallel_for(chunks, 1, [&](int64_t c0, int64_t c1) {
    thread_local std::vector<float> a_buf;
    for (int64_t ci = c0; ci < c1; ++ci) {
      const int64_t q0 = ci * chunk, pixels = std::min(chunk, M - q0);
      float* pg = grow(a_buf, mpad * pixels);
      prepack_g(q0, pixels, 0, (pixels + kSgemmKBlock - 1) / kSgemmKBlock, pg);
      for (int64_t k0 = 0; k0 < K; k0 += slab) {
        product(q0, pixels, pg, k0, std::min(slab, K - k0), pp + ci * O * K);
      }
    }
  });
  parallel_for(O * K, kElementwiseGrain, [&](int64_t lo, int64_t hi) {
    for (int64_t i = lo; i < hi; ++i) {
      float v = 0.f;
      for (int64_t ci = 0; ci < chunks; ++ci) v += pp[ci * O * K + i];
      dw[i] = v;
    }
  });
  finish_bias();
}

void conv2d_nhwc_bias_grad(int64_t M, int64_t O, const float* gy, const uint16_t* relu_mask,
                           float* db) {
  const int64_t kblocks = (M + kSgemmKBlock - 1) / kSgemmKBlock, words = relu_mask_words(O);
  Tensor partial = Tensor::empty({kblocks, O + 16});
  float* pp = partial.data<float>();
  parallel_for(kblocks, 1, [&](int64_t b0, int64_t b1) {
    for (int64_t b = b0; b < b1; ++b) {
      float* acc = pp + b * (O + 16);
      for (int64_t o = 0; o < O; o += 16) _mm512_storeu_ps(acc + o, _mm512_setzero_ps());
      for (int64_t r = b * kSgemmKBlock; r < std::min(M, (b + 1) * kSgemmKBlock); ++r) {
        for (int64_t o = 0; o < O; o += 16) {
          const auto m = static_cast<__mmask16>(O - o >= 16 ? 0xFFFFu : (1u << (O - o)) - 1u);
          const __m512 v = _mm512_maskz_loadu_ps(m & mask_bits(relu_mask, words, r, o), gy + r * O + o);
          _mm512_storeu_ps(acc + o, _mm512_add_ps(_mm512_loadu_ps(acc + o), v));
        }
      }
    }
  });
  for (int64_t o = 0; o < O; ++o) {
    float v = 0.f;
    for (int64_t b = 0; b < kblocks; ++b) v += pp[b * (O + 16) + o];
    db[o] = v;
  }
}

#else  // no AVX-512: use_nhwc_conv() is false and these are never called

int64_t conv2d_nhwc_col_width(const ConvShape&) { return 0; }
void conv2d_nhwc_forward(const ConvShape&, const float*, const float*, const float*, float*,
                         Layout, bool, float*, uint16_t*) {
  std::abort();
}
void conv2d_nhwc_backward_input(const ConvShape&, const float*, const float*, float*, Layout,
                                const uint16_t*) {
  std::abort();
}
void conv2d_nhwc_backward_weight(const ConvShape&, const float*, const float*, float*, Layout,
                                 const float*, const OutputGradFusion&) {
  std::abort();
}
void conv2d_nhwc_bias_grad(int64_t, int64_t, const float*, const uint16_t*, float*) {
  std::abort();
}

#endif

}  // namespace histpol::ag::detail
