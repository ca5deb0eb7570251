// The direct convolution of conv_kernel.hpp. With K = C * KH * KW and a sample's P = OH * OW
// output pixels, per sample:
//   forward   y[O, P]  = W[O, K] . X[K, P]        (X: the implicit im2col of the image)
//   input     dX[K, P] = W^T[K, O] . G[O, P]      (then added back onto the image: col2im)
//   weight    dW[O, K] = sum over samples of G[O, P] . X[K, P]^T
// W and W^T are packed once per call; X and G are packed panel by panel straight from the NCHW
// tensors, so the matrices above never exist. Columns run over the pixels of several samples
// when a sample has few (deep layers), which keeps the kernel's 32-wide tiles full.
#include "libcore/autograd/conv_kernel.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <vector>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "libcore/autograd/gemm_kernel.hpp"
#include "libcore/autograd/parallel.hpp"
#include "libcore/autograd/tensor.hpp"

namespace histpol::ag::detail {
namespace {

ConvPath g_conv_path = [] {
  const char* v = std::getenv("HISTPOL_CONV");
  if (v != nullptr && std::strcmp(v, "im2col") == 0) return ConvPath::kIm2col;
  if (v != nullptr && std::strcmp(v, "direct") == 0) return ConvPath::kDirect;
  if (v != nullptr && std::strcmp(v, "nhwc") == 0) return ConvPath::kNhwc;
  return ConvPath::kAuto;
}();

// kAuto's cut: on the benchmark CNN (docs/benchmarks.md) the 3-channel stem (k = 27) is faster
// direct, while the deeper layers (k >= 288) are 20-45% slower direct than NHWC (im2col or the
// NHWC implicit GEMM), whose packers copy C-long contiguous runs where the direct packer
// gathers strided pixels; they run the NHWC kernels of conv_nhwc.cpp.
constexpr int64_t kAutoDirectMaxK = 64;

constexpr int64_t kMR = kSgemmMR, kNR = kSgemmNR;
// Columns per product: a 256-deep k block of 256 packed columns is 256 KiB, which stays in L2.
constexpr int64_t kSlabCols = 256;

// A run of consecutive output pixels in one output row: columns [j, j + len) of a panel are
// pixels (n, oh, ow0 .. ow0 + len).
struct Run {
  int64_t j, len, n, oh, ow0;
};

// Splits pixel columns [q0, q0 + count) (column q = pixel q of the column space starting at
// sample n0) into row runs; returns how many. out must hold count + 1 runs.
int64_t pixel_runs(const ConvShape& s, int64_t n0, int64_t q0, int64_t count, Run* out) {
  const int64_t P = s.OH * s.OW;
  int64_t runs = 0;
  for (int64_t q = q0; q < q0 + count;) {
    const int64_t n = q / P, pix = q % P, oh = pix / s.OW, ow = pix % s.OW;
    const int64_t len = std::min(s.OW - ow, q0 + count - q);
    out[runs++] = {q - q0, len, n0 + n, oh, ow};
    q += len;
  }
  return runs;
}

// The run's pixels t in [lo, hi) read input column (ow0 + t) * SW + off inside [0, W); the
// others fall in the padding.
struct Valid {
  int64_t lo, hi;
};
inline int64_t div_by_stride(int64_t v, int64_t SW) {  // v >= 0; strides 1 and 2 are common
  return SW == 1 ? v : SW == 2 ? v >> 1 : v / SW;
}
inline Valid valid_range(int64_t ow0, int64_t len, int64_t SW, int64_t off, int64_t W) {
  const int64_t a = -off - ow0 * SW, b = W - 1 - off - ow0 * SW;
  const int64_t lo = std::min(len, a <= 0 ? int64_t{0} : div_by_stride(a + SW - 1, SW));
  const int64_t hi = b < 0 ? lo : std::max(lo, std::min(len, div_by_stride(b, SW) + 1));
  return {lo, hi};
}

// Bits [lo, hi) of 16 lanes, for the chunk of a run starting at pixel t0.
inline uint32_t lane_bits(int64_t t0, Valid v) {
  const int64_t lo = std::clamp<int64_t>(v.lo - t0, 0, 16), hi = std::clamp<int64_t>(v.hi - t0, 0, 16);
  return hi <= lo ? 0u : ((1u << hi) - 1u) & ~((1u << lo) - 1u);
}

#if defined(__AVX512F__)
// Indices picking the even floats of two registers (stride-2 reads), and spreading 8 floats
// to the even lanes of one (stride-2 writes).
inline __m512i even_of_two() {
  return _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
}
inline __m512i spread_low() { return _mm512_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7); }
inline __m512i spread_high() {
  return _mm512_setr_epi32(8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13, 14, 14, 15, 15);
}
inline __mmask16 even_lanes(uint32_t bits8) { return static_cast<__mmask16>(_pdep_u32(bits8, 0x5555u)); }
#endif

// d[t] = row[(ow0 + t) * SW + off] for t < len, zero in the padding (row null: all of it is).
inline void gather_run(const float* row, int64_t ow0, int64_t len, int64_t SW, int64_t off,
                       int64_t W, float* d) {
  if (row == nullptr) {
    std::fill_n(d, len, 0.f);
    return;
  }
  const Valid v = valid_range(ow0, len, SW, off, W);
#if defined(__AVX512F__)
  if (SW <= 2) {
    // Masked loads never touch the padding lanes, so the addresses may run past the row.
    const float* src = row + ow0 * SW + off;
    for (int64_t t0 = 0; t0 < len; t0 += 16) {
      const uint32_t bits = lane_bits(t0, v);
      const auto store = static_cast<__mmask16>(len - t0 >= 16 ? 0xFFFFu : (1u << (len - t0)) - 1u);
      __m512 x;
      if (SW == 1) {
        x = _mm512_maskz_loadu_ps(static_cast<__mmask16>(bits), src + t0);
      } else {
        const __m512 lo = _mm512_maskz_loadu_ps(even_lanes(bits & 0xFFu), src + 2 * t0);
        const __m512 hi = _mm512_maskz_loadu_ps(even_lanes(bits >> 8), src + 2 * t0 + 16);
        x = _mm512_permutex2var_ps(lo, even_of_two(), hi);
      }
      _mm512_mask_storeu_ps(d + t0, store, x);
    }
    return;
  }
#endif
  for (int64_t t = 0; t < len; ++t) {
    d[t] = t >= v.lo && t < v.hi ? row[(ow0 + t) * SW + off] : 0.f;
  }
}

// row[(ow0 + t) * SW + off] += src[t] for the run's pixels t outside the padding.
inline void scatter_add_run(float* row, int64_t ow0, int64_t len, int64_t SW, int64_t off,
                            int64_t W, const float* src) {
  const Valid v = valid_range(ow0, len, SW, off, W);
#if defined(__AVX512F__)
  if (SW <= 2) {
    float* dst = row + ow0 * SW + off;
    for (int64_t t0 = 0; t0 < len; t0 += 16) {
      const uint32_t bits = lane_bits(t0, v);
      if (bits == 0) continue;
      const __m512 x = _mm512_maskz_loadu_ps(static_cast<__mmask16>(bits), src + t0);
      if (SW == 1) {
        const auto m = static_cast<__mmask16>(bits);
        float* p = dst + t0;
        _mm512_mask_storeu_ps(p, m, _mm512_add_ps(_mm512_maskz_loadu_ps(m, p), x));
      } else {
        const __mmask16 m0 = even_lanes(bits & 0xFFu), m1 = even_lanes(bits >> 8);
        float* p = dst + 2 * t0;
        _mm512_mask_storeu_ps(p, m0, _mm512_add_ps(_mm512_maskz_loadu_ps(m0, p),
                                                   _mm512_permutexvar_ps(spread_low(), x)));
        _mm512_mask_storeu_ps(p + 16, m1, _mm512_add_ps(_mm512_maskz_loadu_ps(m1, p + 16),
                                                        _mm512_permutexvar_ps(spread_high(), x)));
      }
    }
    return;
  }
#endif
  for (int64_t t = v.lo; t < v.hi; ++t) row[(ow0 + t) * SW + off] += src[t];
}

// The input row (n, c, h) a tap reads, or null when h is in the padding.
inline const float* input_row(const ConvShape& s, const float* x, int64_t n, int64_t c,
                              int64_t h) {
  return h < 0 || h >= s.H ? nullptr : x + ((n * s.C + c) * s.H + h) * s.W;
}

struct Tap {
  int64_t c, kh, kw;
};
// The (c, kh, kw) of every weight column, in the weight's order: looked up, not divided out,
// in the packing loops.
const Tap* taps_of(const ConvShape& s) {
  thread_local std::vector<Tap> taps;
  thread_local ConvShape shape{};
  const int64_t K = s.C * s.KH * s.KW;
  if (static_cast<int64_t>(taps.size()) != K || shape.KH != s.KH || shape.KW != s.KW) {
    taps.resize(static_cast<size_t>(K));
    for (int64_t k = 0; k < K; ++k) {
      const int64_t t = k % (s.KH * s.KW);
      taps[static_cast<size_t>(k)] = {k / (s.KH * s.KW), t / s.KW, t % s.KW};
    }
    shape = s;
  }
  return taps.data();
}

// Samples per column block: enough that a block has at least 256 pixel columns.
int64_t samples_per_block(const ConvShape& s) {
  const int64_t P = s.OH * s.OW;
  return std::clamp<int64_t>((256 + P - 1) / P, 1, s.N);
}

// A per-thread scratch buffer that only grows (allocation-free in the steady state).
template <class T>
T* scratch(std::vector<T>& v, int64_t count) {
  if (static_cast<int64_t>(v.size()) < count) v.resize(static_cast<size_t>(count));
  return v.data();
}

}  // namespace

void set_conv_path(ConvPath path) { g_conv_path = path; }
bool use_direct_conv(int64_t k) {
  if (!have_fast_sgemm()) return false;
  return g_conv_path == ConvPath::kDirect || (g_conv_path == ConvPath::kAuto && k < kAutoDirectMaxK);
}
bool use_channels_last_conv() { return have_fast_sgemm() && g_conv_path != ConvPath::kIm2col; }
bool use_nhwc_conv(int64_t k) {
  if (!have_fast_sgemm()) return false;
  return g_conv_path == ConvPath::kNhwc || (g_conv_path == ConvPath::kAuto && k >= kAutoDirectMaxK);
}

void conv2d_direct_forward(const ConvShape& s, const float* x, const float* w, const float* bias,
                           float* y) {
  const int64_t K = s.C * s.KH * s.KW, P = s.OH * s.OW, O = s.O;
  Tensor packed_w = Tensor::empty({packed_a_floats(O, K)});
  pack_a_all(false, w, K, O, K, packed_w.data<float>());
  const float* pw = packed_w.data<float>();
  const Tap* taps = taps_of(s);
  const int64_t spb = samples_per_block(s), blocks = (s.N + spb - 1) / spb;
  count_gemm_flops(2 * O * K * P * s.N);
  parallel_for(blocks, 1, [&](int64_t b0, int64_t b1) {
    thread_local std::vector<float> block_out;
    for (int64_t blk = b0; blk < b1; ++blk) {
      const int64_t n0 = blk * spb, ns = std::min(spb, s.N - n0), cols = ns * P;
      // One sample's output is y[n0] itself; several samples' go through [O, cols] scratch.
      float* out = ns == 1 ? y + n0 * O * P : scratch(block_out, O * cols);
      if (bias) {
        for (int64_t o = 0; o < O; ++o) std::fill_n(out + o * cols, cols, bias[o]);
      }
      // B = X: rows (c, kh, kw), columns the block's pixels.
      auto pack_x = [&](int64_t first, int64_t count, int64_t p0, int64_t kc, float* dst) {
        Run runs[kNR + 1];
        for (int64_t jr = 0; jr < count; jr += kNR) {
          const int64_t nr = std::min(kNR, count - jr);
          const int64_t nruns = pixel_runs(s, n0, first + jr, nr, runs);
          float* d = dst + jr * kc;
          for (int64_t p = 0; p < kc; ++p, d += kNR) {
            const Tap t = taps[p0 + p];
            for (int64_t r = 0; r < nruns; ++r) {
              const Run& u = runs[r];
              gather_run(input_row(s, x, u.n, t.c, u.oh * s.SH - s.PH + t.kh), u.ow0, u.len,
                         s.SW, t.kw - s.PW, s.W, d + u.j);
            }
            std::fill(d + nr, d + kNR, 0.f);
          }
        }
      };
      // Column slabs keep each packed B block in L2 between its packing and its use.
      for (int64_t q0 = 0; q0 < cols; q0 += kSlabCols) {
        const int64_t nq = std::min(kSlabCols, cols - q0);
        auto pack_slab = [&](int64_t first, int64_t count, int64_t p0, int64_t kc, float* dst) {
          pack_x(q0 + first, count, p0, kc, dst);
        };
        sgemm_panels(O, nq, K, pw, nullptr, pack_slab, out + q0, cols, bias != nullptr);
      }
      if (ns > 1) {
        for (int64_t n = 0; n < ns; ++n)
          for (int64_t o = 0; o < O; ++o)
            std::copy_n(out + o * cols + n * P, P, y + ((n0 + n) * O + o) * P);
      }
    }
  });
}

void conv2d_direct_backward_input(const ConvShape& s, const float* gy, const float* w,
                                  float* dx) {
  const int64_t K = s.C * s.KH * s.KW, P = s.OH * s.OW, O = s.O, HW = s.H * s.W;
  Tensor packed_wt = Tensor::empty({packed_a_floats(K, O)});
  pack_a_all(true, w, K, K, O, packed_wt.data<float>());
  const float* pwt = packed_wt.data<float>();
  const Tap* taps = taps_of(s);
  count_gemm_flops(2 * O * K * P * s.N);
  const int64_t spb = samples_per_block(s), blocks = (s.N + spb - 1) / spb;
  // Columns per product: dX's [K, cols] slab stays in L2 for the col2im that follows.
  const int64_t slab_cols = std::max<int64_t>(kNR, (1 << 17) / K / kNR * kNR);
  parallel_for(blocks, 1, [&](int64_t b0, int64_t b1) {
    thread_local std::vector<float> slab_buf;
    thread_local std::vector<Run> run_buf;
    for (int64_t blk = b0; blk < b1; ++blk) {
      const int64_t n0 = blk * spb, ns = std::min(spb, s.N - n0), cols = ns * P;
      std::fill_n(dx + n0 * s.C * HW, ns * s.C * HW, 0.f);
      for (int64_t q0 = 0; q0 < cols; q0 += slab_cols) {
        const int64_t nq = std::min(slab_cols, cols - q0);
        // B = G: rows o, columns the slab's pixels, contiguous runs of gy.
        auto pack_g = [&](int64_t first, int64_t count, int64_t p0, int64_t kc, float* dst) {
          for (int64_t jr = 0; jr < count; jr += kNR) {
            const int64_t nr = std::min(kNR, count - jr);
            float* d = dst + jr * kc;
            for (int64_t p = 0; p < kc; ++p, d += kNR) {
              for (int64_t j = 0; j < nr;) {
                const int64_t q = q0 + first + jr + j, n = n0 + q / P, pix = q % P;
                const int64_t len = std::min(P - pix, nr - j);
                std::copy_n(gy + (n * O + p0 + p) * P + pix, len, d + j);
                j += len;
              }
              std::fill(d + nr, d + kNR, 0.f);
            }
          }
        };
        float* slab = scratch(slab_buf, K * nq);
        sgemm_panels(K, nq, O, pwt, nullptr, pack_g, slab, nq, false);
        // col2im of the slab, from cache: every (c, kh, kw) row adds onto its input pixels.
        Run* runs = scratch(run_buf, nq + 1);
        const int64_t nruns = pixel_runs(s, n0, q0, nq, runs);
        for (int64_t kcol = 0; kcol < K; ++kcol) {
          const Tap t = taps[kcol];
          const float* v = slab + kcol * nq;
          for (int64_t r = 0; r < nruns; ++r) {
            const Run& u = runs[r];
            const int64_t h = u.oh * s.SH - s.PH + t.kh;
            if (h < 0 || h >= s.H) continue;
            scatter_add_run(dx + ((u.n * s.C + t.c) * s.H + h) * s.W, u.ow0, u.len, s.SW,
                            t.kw - s.PW, s.W, v + u.j);
          }
        }
      }
    }
  });
}

void conv2d_direct_backward_weight(const ConvShape& s, const float* gy, const float* x, float* dw,
                                   bool accumulate) {
  const int64_t K = s.C * s.KH * s.KW, P = s.OH * s.OW, O = s.O;
  // The sum over samples is cut into fixed chunks (a shape-only choice, so the summation order
  // and the result do not depend on the thread count), each with a private partial product,
  // then added in chunk order.
  const int64_t spc = std::max((256 + P - 1) / P, (s.N + 7) / 8);
  const int64_t chunks = (s.N + spc - 1) / spc;
  Tensor partial = Tensor::empty({chunks, O, K});
  float* pp = partial.data<float>();
  const Tap* taps = taps_of(s);
  count_gemm_flops(2 * O * K * P * s.N);
  parallel_for(chunks, 1, [&](int64_t c0, int64_t c1) {
    for (int64_t ci = c0; ci < c1; ++ci) {
      const int64_t n0 = ci * spc, pixels = std::min(spc, s.N - n0) * P;
      // A = G: rows o, k the chunk's pixels; a transposing copy per sample.
      auto pack_g = [&](int64_t first, int64_t count, int64_t p0, int64_t kc, float* dst) {
        for (int64_t ir = 0; ir < count; ir += kMR) {
          const int64_t mr = std::min(kMR, count - ir);
          for (int64_t p = 0; p < kc;) {
            const int64_t q = p0 + p, n = n0 + q / P, pix = q % P;
            const int64_t len = std::min(P - pix, kc - p);
            pack_transposed(gy + (n * O + first + ir) * P + pix, P, mr, len,
                            dst + ir * kc + p * kMR, kMR);
            p += len;
          }
        }
      };
      // B = X^T: rows the chunk's pixels, columns (c, kh, kw). Each column is gathered as a
      // contiguous run of pixels, then the panel is transposed into place.
      auto pack_x = [&](int64_t first, int64_t count, int64_t p0, int64_t kc, float* dst) {
        thread_local std::vector<Run> run_buf;
        thread_local std::vector<float> rows_buf;
        Run* runs = scratch(run_buf, kc + 1);
        float* rows = scratch(rows_buf, kNR * kc);
        const int64_t nruns = pixel_runs(s, n0, p0, kc, runs);
        for (int64_t jr = 0; jr < count; jr += kNR) {
          const int64_t nr = std::min(kNR, count - jr);
          for (int64_t j = 0; j < nr; ++j) {
            const Tap t = taps[first + jr + j];
            for (int64_t r = 0; r < nruns; ++r) {
              const Run& u = runs[r];
              gather_run(input_row(s, x, u.n, t.c, u.oh * s.SH - s.PH + t.kh), u.ow0, u.len,
                         s.SW, t.kw - s.PW, s.W, rows + j * kc + u.j);
            }
          }
          std::fill(rows + nr * kc, rows + kNR * kc, 0.f);
          pack_transposed(rows, kc, kNR, kc, dst + jr * kc, kNR);
        }
      };
      const PanelPacker pack_a = pack_g;
      for (int64_t k0 = 0; k0 < K; k0 += kSlabCols) {
        const int64_t nk = std::min(kSlabCols, K - k0);
        auto pack_slab = [&](int64_t first, int64_t count, int64_t p0, int64_t kc, float* dst) {
          pack_x(k0 + first, count, p0, kc, dst);
        };
        sgemm_panels(O, nk, pixels, nullptr, &pack_a, pack_slab, pp + ci * O * K + k0, K, false);
      }
    }
  });
  parallel_for(O * K, kElementwiseGrain, [&](int64_t lo, int64_t hi) {
    for (int64_t i = lo; i < hi; ++i) {
      float v = accumulate ? dw[i] : 0.f;
      for (int64_t ci = 0; ci < chunks; ++ci) v += pp[ci * O * K + i];
      dw[i] = v;
    }
  });
}

}  // namespace histpol::ag::detail
