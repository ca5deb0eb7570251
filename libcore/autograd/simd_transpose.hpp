// The 16 x 16 float transpose in AVX-512 registers that the layout transposes and the GEMM and
// convolution packers share.
#pragma once

#if defined(__AVX512F__)
#include <immintrin.h>

namespace histpol::ag::detail {

// r[i] lane j becomes r[j] lane i: 32-bit unpacks, 64-bit shuffles, then two rounds of 128-bit
// lane shuffles (64 shuffles for 256 floats).
inline void transpose16_in_registers(__m512 (&r)[16]) {
  __m512 t[16];
  for (int i = 0; i < 16; i += 2) {
    t[i] = _mm512_unpacklo_ps(r[i], r[i + 1]);
    t[i + 1] = _mm512_unpackhi_ps(r[i], r[i + 1]);
  }
  for (int g = 0; g < 16; g += 4) {  // r[g + j], lane L: rows g .. g + 3 of column 4L + j
    r[g] = _mm512_shuffle_ps(t[g], t[g + 2], 0x44);
    r[g + 1] = _mm512_shuffle_ps(t[g], t[g + 2], 0xEE);
    r[g + 2] = _mm512_shuffle_ps(t[g + 1], t[g + 3], 0x44);
    r[g + 3] = _mm512_shuffle_ps(t[g + 1], t[g + 3], 0xEE);
  }
  for (int j = 0; j < 4; ++j) {
    const __m512 c0 = _mm512_shuffle_f32x4(r[j], r[4 + j], 0x88);
    const __m512 c1 = _mm512_shuffle_f32x4(r[j], r[4 + j], 0xDD);
    const __m512 c2 = _mm512_shuffle_f32x4(r[8 + j], r[12 + j], 0x88);
    const __m512 c3 = _mm512_shuffle_f32x4(r[8 + j], r[12 + j], 0xDD);
    t[j] = _mm512_shuffle_f32x4(c0, c2, 0x88);
    t[8 + j] = _mm512_shuffle_f32x4(c0, c2, 0xDD);
    t[4 + j] = _mm512_shuffle_f32x4(c1, c3, 0x88);
    t[12 + j] = _mm512_shuffle_f32x4(c1, c3, 0xDD);
  }
  for (int i = 0; i < 16; ++i) r[i] = t[i];
}

}  // namespace histpol::ag::detail

#endif
