// Tiled layout transposes ([N, A, B] -> [N, B, A] per sample, optionally adding a per-column
// value): the NCHW <-> NHWC conversions of the convolutions and of to_channels_last.
#pragma once

#include <algorithm>
#include <cstdint>
#include <type_traits>

#if defined(__SSE__)
#include <immintrin.h>
#endif

#include "libcore/autograd/parallel.hpp"
#include "libcore/autograd/simd_transpose.hpp"

namespace histpol::ag::detail {

#if defined(__AVX512F__)
// dst[c * ld_dst + r] = src[r * ld_src + c] (+ add[c]) for one 16 x 16 block, in registers.
inline void transpose16(const float* src, int64_t ld_src, float* dst, int64_t ld_dst,
                        const float* add) {
  __m512 r[16];
  for (int i = 0; i < 16; ++i) r[i] = _mm512_loadu_ps(src + i * ld_src);
  transpose16_in_registers(r);
  for (int c = 0; c < 16; ++c) {
    const __m512 v = add ? _mm512_add_ps(r[c], _mm512_set1_ps(add[c])) : r[c];
    _mm512_storeu_ps(dst + c * ld_dst, v);
  }
}
#endif

// dst[c, r] = src[r, c] (+ add[c]) for rows [r0, r1) and columns [c0, c1) of an R x C
// row-major block; float goes 4 x 4 through SSE registers.
template <class T>
void transpose_part(const T* src, int64_t R, int64_t C, T* dst, const T* add, int64_t r0,
                    int64_t r1, int64_t c0, int64_t c1) {
  int64_t c = c0;
#if defined(__SSE__)
  if constexpr (std::is_same_v<T, float>) {
    const int64_t r4 = r0 + (r1 - r0) / 4 * 4;
    for (; c + 4 <= c1; c += 4) {
      const __m128 a = add ? _mm_loadu_ps(add + c) : _mm_setzero_ps();
      int64_t r = r0;
      for (; r < r4; r += 4) {
        __m128 x0 = _mm_loadu_ps(src + r * C + c), x1 = _mm_loadu_ps(src + (r + 1) * C + c);
        __m128 x2 = _mm_loadu_ps(src + (r + 2) * C + c), x3 = _mm_loadu_ps(src + (r + 3) * C + c);
        _MM_TRANSPOSE4_PS(x0, x1, x2, x3);  // x_i = column c + i, rows r .. r + 3
        _mm_storeu_ps(dst + c * R + r, _mm_add_ps(x0, _mm_shuffle_ps(a, a, 0x00)));
        _mm_storeu_ps(dst + (c + 1) * R + r, _mm_add_ps(x1, _mm_shuffle_ps(a, a, 0x55)));
        _mm_storeu_ps(dst + (c + 2) * R + r, _mm_add_ps(x2, _mm_shuffle_ps(a, a, 0xAA)));
        _mm_storeu_ps(dst + (c + 3) * R + r, _mm_add_ps(x3, _mm_shuffle_ps(a, a, 0xFF)));
      }
      for (; r < r1; ++r) {
        for (int64_t i = 0; i < 4; ++i) dst[(c + i) * R + r] = src[r * C + c + i] + (add ? add[c + i] : 0.f);
      }
    }
  }
#endif
  for (; c < c1; ++c) {
    const T a = add ? add[c] : T(0);
    T* d = dst + c * R;
    for (int64_t r = r0; r < r1; ++r) d[r] = src[r * C + c] + a;
  }
}

// dst[c, r] = src[r, c] (+ add[c]) for an R x C row-major block, in 32 x 32 tiles so both
// sides move whole cache lines; float tiles go 16 x 16 through AVX-512 registers where the
// build has them, the rest 4 x 4 through SSE.
template <class T>
void transpose_tiles(const T* src, int64_t R, int64_t C, T* dst, const T* add) {
  constexpr int64_t kTile = 32;
  for (int64_t r0 = 0; r0 < R; r0 += kTile) {
    const int64_t r1 = std::min(R, r0 + kTile);
    for (int64_t c0 = 0; c0 < C; c0 += kTile) {
      const int64_t c1 = std::min(C, c0 + kTile);
#if defined(__AVX512F__)
      if constexpr (std::is_same_v<T, float>) {
        const int64_t r16 = r0 + (r1 - r0) / 16 * 16, c16 = c0 + (c1 - c0) / 16 * 16;
        for (int64_t r = r0; r < r16; r += 16)
          for (int64_t c = c0; c < c16; c += 16)
            transpose16(src + r * C + c, C, dst + c * R + r, R, add ? add + c : nullptr);
        transpose_part(src, R, C, dst, add, r0, r16, c16, c1);  // right strip
        transpose_part(src, R, C, dst, add, r16, r1, c0, c1);   // bottom strip
        continue;
      }
#endif
      transpose_part(src, R, C, dst, add, r0, r1, c0, c1);
    }
  }
}

#if defined(__AVX512F__)
// dst[b * 3 + a] = src[a * B + b]: three planes (an RGB image) interleaved, 16 pixels (48
// floats) at a time through two permutes per output register.
inline void interleave3(const float* src, int64_t B, float* dst) {
  alignas(64) int32_t ab[3][16], cc[3][16];
  __mmask16 from_c[3] = {0, 0, 0};
  for (int k = 0; k < 3; ++k) {
    for (int l = 0; l < 16; ++l) {
      const int g = 16 * k + l, ch = g % 3;
      const int pix = g / 3 - (16 * k) / 3;  // pixel within the register window of chunk k
      ab[k][l] = ch == 0 ? pix : 16 + pix;
      cc[k][l] = pix;
      if (ch == 2) from_c[k] = static_cast<__mmask16>(from_c[k] | (1u << l));
    }
  }
  int64_t b = 0;
  for (; b + 26 <= B; b += 16) {  // windows of 16 pixels from b, b + 5 and b + 10
    for (int k = 0; k < 3; ++k) {
      const int64_t w0 = b + (16 * k) / 3;
      const __m512 r = _mm512_loadu_ps(src + w0), g = _mm512_loadu_ps(src + B + w0);
      const __m512 bl = _mm512_loadu_ps(src + 2 * B + w0);
      const __m512 t = _mm512_permutex2var_ps(r, _mm512_load_si512(ab[k]), g);
      _mm512_storeu_ps(dst + 3 * b + 16 * k,
                       _mm512_mask_permutexvar_ps(t, from_c[k], _mm512_load_si512(cc[k]), bl));
    }
  }
  for (; b < B; ++b) {
    for (int a = 0; a < 3; ++a) dst[b * 3 + a] = src[a * B + b];
  }
}
#endif

// [N, A, B] -> [N, B, A] per sample (+ add[b]), spread over samples.
template <class T>
void transpose_samples(int64_t N, int64_t A, int64_t B, const T* src, T* dst, const T* add = nullptr) {
  parallel_for(N, 1, [&](int64_t b, int64_t e) {
    for (int64_t n = b; n < e; ++n) {
#if defined(__AVX512F__)
      if constexpr (std::is_same_v<T, float>) {
        if (A == 3 && add == nullptr) {
          interleave3(src + n * A * B, B, dst + n * A * B);
          continue;
        }
      }
#endif
      transpose_tiles(src + n * A * B, A, B, dst + n * A * B, add);
    }
  });
}

}  // namespace histpol::ag::detail
