// The float32 GEMM of gemm_kernel.hpp. Loop nest as in BLIS (Van Zee & van de Geijn 2015): for
// each NC-wide column block and KC-deep k block, B is packed into NR-wide panels (one panel
// stays in L1 while it is used); for each MC-tall row block, A is packed into MR-tall panels
// (the block stays in L2); the micro-kernel then multiplies one A panel by one B panel into a
// 12 x 32 tile of C held in 24 zmm registers. Edge tiles run a kernel instantiated for fewer
// rows and store through column masks, so no padding is computed.
#include "libcore/autograd/gemm_kernel.hpp"
#include "libcore/autograd/simd_transpose.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <new>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace histpol::ag::detail {

#if defined(__AVX512F__)

namespace {

constexpr int64_t kMR = kSgemmMR, kNR = kSgemmNR, kKC = kSgemmKBlock, kMC = 144, kNC = 3072;

// c[i, j] (+)= sum_p a[p * 12 + i] * b[p * 32 + j] for i < M and the columns j < 32 whose bits
// are set in (mask1 << 16 | mask0). M < 12 serves the bottom edge without computing padding
// rows; the masks serve the right edge. Every element is summed in the same order either way.
//
// A is a packed panel (kPacked: element (i, p) at a[p * 12 + i]) or read in place from the
// operand (element (i, p) at a[i * rs + p * ks]), which skips packing when n is small and a
// packed panel would be used only once or twice.
template <int M, bool kPacked>
inline void micro_kernel(int64_t kc, const float* __restrict a, int64_t rs_in, int64_t ks_in,
                         const float* __restrict b, float* c, int64_t ldc, bool add,
                         __mmask16 mask0, __mmask16 mask1) {
  const int64_t rs = kPacked ? 1 : rs_in, ks = kPacked ? kMR : ks_in;
  __m512 r[M][2];
#pragma GCC unroll 12
  for (int i = 0; i < M; ++i) r[i][0] = r[i][1] = _mm512_setzero_ps();
  for (int64_t p = 0; p < kc; ++p) {
    const __m512 b0 = _mm512_load_ps(b), b1 = _mm512_load_ps(b + 16);
#pragma GCC unroll 12
    for (int i = 0; i < M; ++i) {
      const __m512 av = _mm512_set1_ps(a[i * rs]);
      r[i][0] = _mm512_fmadd_ps(av, b0, r[i][0]);
      r[i][1] = _mm512_fmadd_ps(av, b1, r[i][1]);
    }
    a += ks;
    b += kNR;
  }
  const bool full = mask0 == 0xFFFF && mask1 == 0xFFFF;
#pragma GCC unroll 12
  for (int i = 0; i < M; ++i) {
    float* ci = c + i * ldc;
    if (full) {
      if (add) {
        r[i][0] = _mm512_add_ps(_mm512_loadu_ps(ci), r[i][0]);
        r[i][1] = _mm512_add_ps(_mm512_loadu_ps(ci + 16), r[i][1]);
      }
      _mm512_storeu_ps(ci, r[i][0]);
      _mm512_storeu_ps(ci + 16, r[i][1]);
      continue;
    }
    if (add) {
      r[i][0] = _mm512_add_ps(_mm512_maskz_loadu_ps(mask0, ci), r[i][0]);
      r[i][1] = _mm512_add_ps(_mm512_maskz_loadu_ps(mask1, ci + 16), r[i][1]);
    }
    _mm512_mask_storeu_ps(ci, mask0, r[i][0]);
    _mm512_mask_storeu_ps(ci + 16, mask1, r[i][1]);
  }
}

using Kernel = void (*)(int64_t, const float*, int64_t, int64_t, const float*, float*, int64_t,
                        bool, __mmask16, __mmask16);
template <bool kPacked>
constexpr Kernel kKernels[kMR + 1] = {
    nullptr,
    micro_kernel<1, kPacked>,  micro_kernel<2, kPacked>,  micro_kernel<3, kPacked>,
    micro_kernel<4, kPacked>,  micro_kernel<5, kPacked>,  micro_kernel<6, kPacked>,
    micro_kernel<7, kPacked>,  micro_kernel<8, kPacked>,  micro_kernel<9, kPacked>,
    micro_kernel<10, kPacked>, micro_kernel<11, kPacked>, micro_kernel<12, kPacked>};

// Below this many columns, A is read in place instead of packed.
constexpr int64_t kDirectAMaxN = 96;

// d[p * width + r] = src[r * ld + p] for r < rows, p < kc: the transposing copy both packers
// need when the operand's k axis is its contiguous one. 4 x 4 blocks go through SSE registers.
void transpose_pack(const float* src, int64_t ld, int64_t rows, int64_t kc, float* d,
                    int64_t width) {
  // Full panels, 16 k steps at a time, through one 16 x 16 register transpose per 16 rows (a
  // 12-row panel's rows 12-15 are zeros, and each store's 4 spilled zeros are overwritten by
  // the next step's store).
  int64_t p0 = 0;
  if (rows == width && (width == kMR || width == kNR)) {
    for (; p0 + 16 <= kc; p0 += 16) {
      for (int64_t r0 = 0; r0 < rows; r0 += 16) {
        __m512 r[16];
        const int64_t nr = std::min<int64_t>(16, rows - r0);
        for (int64_t i = 0; i < 16; ++i) {
          r[i] = i < nr ? _mm512_loadu_ps(src + (r0 + i) * ld + p0) : _mm512_setzero_ps();
        }
        transpose16_in_registers(r);
        float* dp = d + p0 * width + r0;
        if (nr == 16) {
          for (int64_t q = 0; q < 16; ++q) _mm512_storeu_ps(dp + q * width, r[q]);
        } else {
          for (int64_t q = 0; q < 15; ++q) _mm512_storeu_ps(dp + q * width, r[q]);
          _mm512_mask_storeu_ps(dp + 15 * width, static_cast<__mmask16>((1u << nr) - 1), r[15]);
        }
      }
    }
    if (p0 == kc) return;
  }
  const int64_t r4 = rows / 4 * 4, p4 = p0 + (kc - p0) / 4 * 4;
  for (int64_t r = 0; r < r4; r += 4) {
    const float* s0 = src + r * ld;
    int64_t p = p0;
    for (; p < p4; p += 4) {
      __m128 x0 = _mm_loadu_ps(s0 + p), x1 = _mm_loadu_ps(s0 + ld + p);
      __m128 x2 = _mm_loadu_ps(s0 + 2 * ld + p), x3 = _mm_loadu_ps(s0 + 3 * ld + p);
      _MM_TRANSPOSE4_PS(x0, x1, x2, x3);
      _mm_storeu_ps(d + p * width + r, x0);
      _mm_storeu_ps(d + (p + 1) * width + r, x1);
      _mm_storeu_ps(d + (p + 2) * width + r, x2);
      _mm_storeu_ps(d + (p + 3) * width + r, x3);
    }
    for (; p < kc; ++p) {
      for (int64_t q = 0; q < 4; ++q) d[p * width + r + q] = s0[q * ld + p];
    }
  }
  for (int64_t r = r4; r < rows; ++r) {
    for (int64_t p = p0; p < kc; ++p) d[p * width + r] = src[r * ld + p];
  }
}

// Rows [i0, i0 + mc) and k range [p0, p0 + kc) of op(A) into MR-tall panels: panel r holds
// dst[r * MR * kc + p * MR + i] = op(A)[i0 + r * MR + i, p0 + p]; a short last panel leaves its
// missing rows unwritten (its kernel does not read them).
void pack_a(bool trans_a, const float* a, int64_t lda, int64_t i0, int64_t mc, int64_t p0,
            int64_t kc, float* dst) {
  for (int64_t ir = 0; ir < mc; ir += kMR) {
    const int64_t mr = std::min(kMR, mc - ir);
    float* d = dst + ir * kc;
    if (trans_a) {  // A stored k x m: each k step is a contiguous run of rows
      for (int64_t p = 0; p < kc; ++p) {
        const float* src = a + (p0 + p) * lda + i0 + ir;
        for (int64_t i = 0; i < mr; ++i) d[p * kMR + i] = src[i];
      }
    } else {
      transpose_pack(a + (i0 + ir) * lda + p0, lda, mr, kc, d, kMR);  // rows past mr unread
    }
  }
}

// k range [p0, p0 + kc) and columns [j0, j0 + nc) of op(B) into NR-wide panels:
// dst[r * NR * kc + p * NR + j] = op(B)[p0 + p, j0 + r * NR + j].
void pack_b(bool trans_b, const float* b, int64_t ldb, int64_t p0, int64_t kc, int64_t j0,
            int64_t nc, float* dst) {
  for (int64_t jr = 0; jr < nc; jr += kNR) {
    const int64_t nr = std::min(kNR, nc - jr);
    float* d = dst + jr * kc;
    if (!trans_b) {
      for (int64_t p = 0; p < kc; ++p) {
        const float* src = b + (p0 + p) * ldb + j0 + jr;
        if (nr == kNR) {
          std::memcpy(d + p * kNR, src, kNR * sizeof(float));
          continue;
        }
        int64_t j = 0;
        for (; j < nr; ++j) d[p * kNR + j] = src[j];
        for (; j < kNR; ++j) d[p * kNR + j] = 0.f;
      }
    } else {  // B stored n x k: a transposing copy; padding columns are zeroed
      transpose_pack(b + (j0 + jr) * ldb + p0, ldb, nr, kc, d, kNR);
      if (nr < kNR) {
        for (int64_t p = 0; p < kc; ++p) std::fill(d + p * kNR + nr, d + (p + 1) * kNR, 0.f);
      }
    }
  }
}

// Per-thread packing buffers, allocated once per thread.
struct Buffers {
  float* a = static_cast<float*>(std::aligned_alloc(64, kMC * kKC * sizeof(float)));
  float* b = static_cast<float*>(std::aligned_alloc(64, kKC * kNC * sizeof(float)));
  Buffers() {
    if (a == nullptr || b == nullptr) throw std::bad_alloc();
  }
  ~Buffers() {
    std::free(a);
    std::free(b);
  }
};

// One set per thread, shared by every entry point (none of them nests inside another).
Buffers& thread_buffers() {
  thread_local Buffers buf;
  return buf;
}

}  // namespace

// HISTPOL_GEMM=eigen falls back to Eigen's GEMM, to tell kernel effects from model effects.
bool have_fast_sgemm() {
  static const bool enabled = [] {
    const char* v = std::getenv("HISTPOL_GEMM");
    return v == nullptr || std::strcmp(v, "eigen") != 0;
  }();
  return enabled;
}

namespace {

// The macro-kernel: rows [0, m) of C against one packed k block of B (columns [0, nc)).
void multiply_block(bool trans_a, bool direct_a, int64_t m, int64_t nc, int64_t pc, int64_t kc,
                    const float* a, int64_t lda, const float* packed_b, float* c, int64_t ldc,
                    bool add, float* a_buffer) {
  for (int64_t ic = 0; ic < m; ic += kMC) {
    const int64_t mc = std::min(kMC, m - ic);
    if (!direct_a) pack_a(trans_a, a, lda, ic, mc, pc, kc, a_buffer);
    for (int64_t jr = 0; jr < nc; jr += kNR) {
      const int64_t nr = std::min(kNR, nc - jr);
      const uint32_t cols = nr == kNR ? 0xFFFFFFFFu : (1u << nr) - 1;
      const auto mask0 = static_cast<__mmask16>(cols), mask1 = static_cast<__mmask16>(cols >> 16);
      const float* bp = packed_b + jr * kc;
      for (int64_t ir = 0; ir < mc; ir += kMR) {
        const int64_t mr = std::min(kMR, mc - ir);
        float* tile = c + (ic + ir) * ldc + jr;
        if (direct_a) {
          const int64_t row = ic + ir;
          const float* ap = trans_a ? a + pc * lda + row : a + row * lda + pc;
          kKernels<false>[mr](kc, ap, trans_a ? 1 : lda, trans_a ? lda : 1, bp, tile, ldc, add,
                              mask0, mask1);
        } else {
          kKernels<true>[mr](kc, a_buffer + ir * kc, 0, 0, bp, tile, ldc, add, mask0, mask1);
        }
      }
    }
  }
}

bool zero_size(int64_t m, int64_t n, int64_t k, float* c, int64_t ldc, bool accumulate) {
  if (m <= 0 || n <= 0) return true;
  if (k > 0) return false;
  if (!accumulate) {
    for (int64_t i = 0; i < m; ++i) std::fill_n(c + i * ldc, n, 0.f);
  }
  return true;
}

}  // namespace

void sgemm(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, const float* a,
           int64_t lda, const float* b, int64_t ldb, float* c, int64_t ldc, bool accumulate) {
  if (zero_size(m, n, k, c, ldc, accumulate)) return;
  Buffers& buf = thread_buffers();
  const bool direct_a = n <= kDirectAMaxN;
  for (int64_t jc = 0; jc < n; jc += kNC) {
    const int64_t nc = std::min(kNC, n - jc);
    for (int64_t pc = 0; pc < k; pc += kKC) {
      const int64_t kc = std::min(kKC, k - pc);
      pack_b(trans_b, b, ldb, pc, kc, jc, nc, buf.b);
      multiply_block(trans_a, direct_a, m, nc, pc, kc, a, lda, buf.b, c + jc, ldc,
                     accumulate || pc > 0, buf.a);
    }
  }
}

int64_t packed_b_floats(int64_t n, int64_t k) { return (n + kNR - 1) / kNR * kNR * k; }

void pack_b_all(bool trans_b, const float* b, int64_t ldb, int64_t n, int64_t k,
                int64_t block_begin, int64_t block_end, float* packed) {
  const int64_t npad = (n + kNR - 1) / kNR * kNR;
  for (int64_t blk = block_begin; blk < block_end; ++blk) {
    const int64_t pc = blk * kKC, kc = std::min(kKC, k - pc);
    pack_b(trans_b, b, ldb, pc, kc, 0, n, packed + pc * npad);
  }
}

void sgemm_prepacked(bool trans_a, int64_t m, int64_t n, int64_t k, const float* a, int64_t lda,
                     const float* packed_b, float* c, int64_t ldc, bool accumulate) {
  if (zero_size(m, n, k, c, ldc, accumulate)) return;
  Buffers& buf = thread_buffers();
  const bool direct_a = n <= kDirectAMaxN;
  const int64_t npad = (n + kNR - 1) / kNR * kNR;
  for (int64_t pc = 0; pc < k; pc += kKC) {
    // The same k blocks, kernels and summation order as sgemm (whose n blocks of kNC columns
    // only change which columns are computed together, never how).
    multiply_block(trans_a, direct_a, m, n, pc, std::min(kKC, k - pc), a, lda,
                   packed_b + pc * npad, c, ldc, accumulate || pc > 0, buf.a);
  }
}

int64_t packed_a_floats(int64_t m, int64_t k) { return (m + kMR - 1) / kMR * kMR * k; }

void pack_a_all(bool trans_a, const float* a, int64_t lda, int64_t m, int64_t k, float* packed) {
  const int64_t mpad = (m + kMR - 1) / kMR * kMR;
  for (int64_t pc = 0; pc < k; pc += kKC) {
    pack_a(trans_a, a, lda, 0, m, pc, std::min(kKC, k - pc), packed + pc * mpad);
  }
}

void sgemm_panels(int64_t m, int64_t n, int64_t k, const float* packed_a,
                  const PanelPacker* pack_a_fn, PanelPacker pack_b_fn, float* c, int64_t ldc,
                  bool accumulate) {
  if (zero_size(m, n, k, c, ldc, accumulate)) return;
  Buffers& buf = thread_buffers();
  const int64_t mpad = (m + kMR - 1) / kMR * kMR;
  for (int64_t jc = 0; jc < n; jc += kNC) {
    const int64_t nc = std::min(kNC, n - jc);
    for (int64_t pc = 0; pc < k; pc += kKC) {
      const int64_t kc = std::min(kKC, k - pc);
      pack_b_fn(jc, nc, pc, kc, buf.b);
      for (int64_t ic = 0; ic < m; ic += kMC) {
        const int64_t mc = std::min(kMC, m - ic);
        const float* ap = packed_a + pc * mpad + ic * kc;
        if (packed_a == nullptr) {
          (*pack_a_fn)(ic, mc, pc, kc, buf.a);
          ap = buf.a;
        }
        // multiply_block's packed path for this one row block (ic already applied).
        for (int64_t jr = 0; jr < nc; jr += kNR) {
          const int64_t nr = std::min(kNR, nc - jr);
          const uint32_t cols = nr == kNR ? 0xFFFFFFFFu : (1u << nr) - 1;
          const auto mask0 = static_cast<__mmask16>(cols);
          const auto mask1 = static_cast<__mmask16>(cols >> 16);
          for (int64_t ir = 0; ir < mc; ir += kMR) {
            kKernels<true>[std::min(kMR, mc - ir)](kc, ap + ir * kc, 0, 0, buf.b + jr * kc,
                                                   c + (ic + ir) * ldc + jc + jr, ldc,
                                                   accumulate || pc > 0, mask0, mask1);
          }
        }
      }
    }
  }
}

void sgemm_prepacked_b(int64_t m, int64_t n, int64_t k, PanelPacker pack_a_fn,
                       const float* packed_b, float* c, int64_t ldc, bool accumulate) {
  if (zero_size(m, n, k, c, ldc, accumulate)) return;
  Buffers& buf = thread_buffers();
  const int64_t npad = (n + kNR - 1) / kNR * kNR;
  for (int64_t pc = 0; pc < k; pc += kKC) {
    const int64_t kc = std::min(kKC, k - pc);
    const float* pb = packed_b + pc * npad;
    for (int64_t ic = 0; ic < m; ic += kMC) {
      const int64_t mc = std::min(kMC, m - ic);
      pack_a_fn(ic, mc, pc, kc, buf.a);
      for (int64_t jr = 0; jr < n; jr += kNR) {
        const int64_t nr = std::min(kNR, n - jr);
        const uint32_t cols = nr == kNR ? 0xFFFFFFFFu : (1u << nr) - 1;
        const auto mask0 = static_cast<__mmask16>(cols);
        const auto mask1 = static_cast<__mmask16>(cols >> 16);
        for (int64_t ir = 0; ir < mc; ir += kMR) {
          kKernels<true>[std::min(kMR, mc - ir)](kc, buf.a + ir * kc, 0, 0, pb + jr * kc,
                                                 c + (ic + ir) * ldc + jr, ldc,
                                                 accumulate || pc > 0, mask0, mask1);
        }
      }
    }
  }
}

void pack_transposed(const float* src, int64_t ld, int64_t rows, int64_t kc, float* dst,
                     int64_t width) {
  transpose_pack(src, ld, rows, kc, dst, width);
}

#else  // no AVX-512: parallel.cpp keeps Eigen's GEMM

bool have_fast_sgemm() { return false; }

void sgemm(bool, bool, int64_t, int64_t, int64_t, const float*, int64_t, const float*, int64_t,
           float*, int64_t, bool) {
  std::abort();  // unreachable: callers check have_fast_sgemm()
}

int64_t packed_b_floats(int64_t, int64_t) { std::abort(); }
void pack_b_all(bool, const float*, int64_t, int64_t, int64_t, int64_t, int64_t, float*) {
  std::abort();
}
void sgemm_prepacked(bool, int64_t, int64_t, int64_t, const float*, int64_t, const float*,
                     float*, int64_t, bool) {
  std::abort();
}

int64_t packed_a_floats(int64_t, int64_t) { std::abort(); }
void pack_a_all(bool, const float*, int64_t, int64_t, int64_t, float*) { std::abort(); }
void sgemm_panels(int64_t, int64_t, int64_t, const float*, const PanelPacker*, PanelPacker,
                  float*, int64_t, bool) {
  std::abort();
}
void sgemm_prepacked_b(int64_t, int64_t, int64_t, PanelPacker, const float*, float*, int64_t,
                       bool) {
  std::abort();
}
void pack_transposed(const float*, int64_t, int64_t, int64_t, float*, int64_t) { std::abort(); }

#endif

}  // namespace histpol::ag::detail
