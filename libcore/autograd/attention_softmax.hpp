// The per-(batch, head) softmax block of the fused attention kernels (scaled_dot_product_attention
// and multi_head_attention): scaling, key-padding and causal masks, softmax, probability dropout
// and their backward, on one [Lq, Lk] score block. Both kernels differ only in how their GEMMs
// stride through memory, so the numerics live here once.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "libcore/autograd/dropout_mask.hpp"

namespace histpol::ag::detail {

// In place on S [Lq, Lk] (raw scores q.k): S = softmax(scale * S) per row, with key j hidden
// where key_hidden[j] is set (key_hidden may be null) or, if causal, where j > i. A row whose
// keys are all hidden becomes zeros, not NaN.
template <class T>
void masked_softmax_block(T* S, int64_t Lq, int64_t Lk, const uint8_t* key_hidden, bool causal, T scale) {
  constexpr T kHidden = -std::numeric_limits<T>::infinity();
  for (int64_t i = 0; i < Lq; ++i) {
    T* row = S + i * Lk;
    T m = kHidden;
    for (int64_t j = 0; j < Lk; ++j) {
      const bool hidden = (key_hidden && key_hidden[j]) || (causal && j > i);
      row[j] = hidden ? kHidden : row[j] * scale;
      m = std::max(m, row[j]);
    }
    if (m == kHidden) {
      std::fill_n(row, Lk, T(0));
      continue;
    }
    T s = 0;
    for (int64_t j = 0; j < Lk; ++j) s += (row[j] = std::exp(row[j] - m));
    const T inv = T(1) / s;
    for (int64_t j = 0; j < Lk; ++j) row[j] *= inv;
  }
}

// Probability dropout of the block P [Lq, Lk] into out: element (i, j) carries the mask bit of
// global index first + i * Lk + j, so the mask does not depend on how blocks meet threads.
template <class T>
void drop_block(const T* P, T* out, int64_t Lq, int64_t Lk, uint64_t seed, uint64_t first, uint64_t threshold, T keep_scale) {
  for (int64_t i = 0; i < Lq; ++i)
    drop_row(P + i * Lk, out + i * Lk, Lk, seed, first + static_cast<uint64_t>(i * Lk), threshold, keep_scale);
}

// In place on dS [Lq, Lk]: on entry dL/d(the probabilities the value product used), on exit
// dL/d(raw scores). P are the softmax probabilities, Pd the dropped ones (== P without dropout).
template <class T>
void softmax_backward_block(const T* P, const T* Pd, T* dS, int64_t Lq, int64_t Lk, bool dropped, T scale) {
  for (int64_t i = 0; i < Lq; ++i) {
    if (dropped) {
      dropped_softmax_backward_row(P + i * Lk, Pd + i * Lk, dS + i * Lk, Lk, scale);
      continue;
    }
    T* row = dS + i * Lk;
    const T* prow = P + i * Lk;
    T dot = 0;
    for (int64_t j = 0; j < Lk; ++j) dot += row[j] * prow[j];
    for (int64_t j = 0; j < Lk; ++j) row[j] = prow[j] * (row[j] - dot) * scale;
  }
}

}  // namespace histpol::ag::detail
