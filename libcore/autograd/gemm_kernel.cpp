// The float32 GEMM of gemm_kernel.hpp. Loop nest as in BLIS (Van Zee & van de Geijn 2015): for
// each NC-wide column block and KC-deep k block, B is packed into NR-wide panels (one panel
// stays in L1 while it is used); for each MC-tall row block, A is packed into MR-tall panels
// (the block stays in L2); the micro-kernel then multiplies one A panel by one B panel into a
// 12 x 32 tile of C held in 24 zmm registers. Panels are zero-padded, so the kernel never
// branches on edges; edge tiles go through a small buffer.
#include "libcore/autograd/gemm_kernel.hpp"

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

constexpr int64_t kMR = 12, kNR = 32, kKC = kSgemmKBlock, kMC = 144, kNC = 3072;

// c[i, 0:32] (+)= sum_p a[p * 12 + i] * b[p * 32 + 0:32], i < 12.
inline void micro_kernel(int64_t kc, const float* __restrict a, const float* __restrict b,
                         float* c, int64_t ldc, bool add) {
  __m512 r[kMR][2];
#pragma GCC unroll 12
  for (int i = 0; i < kMR; ++i) r[i][0] = r[i][1] = _mm512_setzero_ps();
  for (int64_t p = 0; p < kc; ++p) {
    const __m512 b0 = _mm512_load_ps(b), b1 = _mm512_load_ps(b + 16);
#pragma GCC unroll 12
    for (int i = 0; i < kMR; ++i) {
      const __m512 av = _mm512_set1_ps(a[i]);
      r[i][0] = _mm512_fmadd_ps(av, b0, r[i][0]);
      r[i][1] = _mm512_fmadd_ps(av, b1, r[i][1]);
    }
    a += kMR;
    b += kNR;
  }
#pragma GCC unroll 12
  for (int i = 0; i < kMR; ++i) {
    float* ci = c + i * ldc;
    if (add) {
      r[i][0] = _mm512_add_ps(_mm512_loadu_ps(ci), r[i][0]);
      r[i][1] = _mm512_add_ps(_mm512_loadu_ps(ci + 16), r[i][1]);
    }
    _mm512_storeu_ps(ci, r[i][0]);
    _mm512_storeu_ps(ci + 16, r[i][1]);
  }
}

// Rows [i0, i0 + mc) and k range [p0, p0 + kc) of op(A) into MR-tall panels: panel r holds
// dst[r * MR * kc + p * MR + i] = op(A)[i0 + r * MR + i, p0 + p].
void pack_a(bool trans_a, const float* a, int64_t lda, int64_t i0, int64_t mc, int64_t p0,
            int64_t kc, float* dst) {
  for (int64_t ir = 0; ir < mc; ir += kMR) {
    const int64_t mr = std::min(kMR, mc - ir);
    float* d = dst + ir * kc;
    if (trans_a) {  // A stored k x m: each k step is a contiguous run of rows
      for (int64_t p = 0; p < kc; ++p) {
        const float* src = a + (p0 + p) * lda + i0 + ir;
        int64_t i = 0;
        for (; i < mr; ++i) d[p * kMR + i] = src[i];
        for (; i < kMR; ++i) d[p * kMR + i] = 0.f;
      }
    } else {
      for (int64_t i = 0; i < kMR; ++i) {
        if (i < mr) {
          const float* src = a + (i0 + ir + i) * lda + p0;
          for (int64_t p = 0; p < kc; ++p) d[p * kMR + i] = src[p];
        } else {
          for (int64_t p = 0; p < kc; ++p) d[p * kMR + i] = 0.f;
        }
      }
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
    } else {  // B stored n x k: a transposing copy, 8 k steps at a time
      for (int64_t p = 0; p < kc; p += 8) {
        const int64_t pl = std::min<int64_t>(8, kc - p);
        for (int64_t j = 0; j < kNR; ++j) {
          if (j < nr) {
            const float* src = b + (j0 + jr + j) * ldb + p0 + p;
            for (int64_t q = 0; q < pl; ++q) d[(p + q) * kNR + j] = src[q];
          } else {
            for (int64_t q = 0; q < pl; ++q) d[(p + q) * kNR + j] = 0.f;
          }
        }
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

}  // namespace

bool have_fast_sgemm() { return true; }

void sgemm(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, const float* a,
           int64_t lda, const float* b, int64_t ldb, float* c, int64_t ldc, bool accumulate) {
  if (m <= 0 || n <= 0) return;
  if (k <= 0) {
    if (!accumulate) {
      for (int64_t i = 0; i < m; ++i) std::fill_n(c + i * ldc, n, 0.f);
    }
    return;
  }
  thread_local Buffers buf;
  alignas(64) float edge[kMR * kNR];
  for (int64_t jc = 0; jc < n; jc += kNC) {
    const int64_t nc = std::min(kNC, n - jc);
    for (int64_t pc = 0; pc < k; pc += kKC) {
      const int64_t kc = std::min(kKC, k - pc);
      pack_b(trans_b, b, ldb, pc, kc, jc, nc, buf.b);
      const bool add = accumulate || pc > 0;
      for (int64_t ic = 0; ic < m; ic += kMC) {
        const int64_t mc = std::min(kMC, m - ic);
        pack_a(trans_a, a, lda, ic, mc, pc, kc, buf.a);
        for (int64_t jr = 0; jr < nc; jr += kNR) {
          const int64_t nr = std::min(kNR, nc - jr);
          for (int64_t ir = 0; ir < mc; ir += kMR) {
            const int64_t mr = std::min(kMR, mc - ir);
            float* tile = c + (ic + ir) * ldc + jc + jr;
            if (mr == kMR && nr == kNR) {
              micro_kernel(kc, buf.a + ir * kc, buf.b + jr * kc, tile, ldc, add);
              continue;
            }
            micro_kernel(kc, buf.a + ir * kc, buf.b + jr * kc, edge, kNR, false);
            for (int64_t i = 0; i < mr; ++i) {
              float* row = tile + i * ldc;
              const float* e = edge + i * kNR;
              for (int64_t j = 0; j < nr; ++j) row[j] = add ? row[j] + e[j] : e[j];
            }
          }
        }
      }
    }
  }
}

#else  // no AVX-512: parallel.cpp keeps Eigen's GEMM

bool have_fast_sgemm() { return false; }

void sgemm(bool, bool, int64_t, int64_t, int64_t, const float*, int64_t, const float*, int64_t,
           float*, int64_t, bool) {
  std::abort();  // unreachable: callers check have_fast_sgemm()
}

#endif

}  // namespace histpol::ag::detail
