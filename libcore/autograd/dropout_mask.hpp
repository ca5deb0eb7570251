// The counter-based dropout mask shared by dropout() and the fused attention kernels: whether
// element i is dropped depends only on (seed, i), never on how a loop is split over threads.
#pragma once

#include <cstdint>

namespace histpol::ag::detail {

// SplitMix64 finaliser.
inline uint64_t mix64(uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// A drop threshold for probability p in [0, 1): element i is dropped when its hash is below it.
inline uint64_t drop_threshold(double p) {
  return static_cast<uint64_t>(p * 18446744073709551616.0);
}

inline bool is_dropped(uint64_t seed, uint64_t index, uint64_t threshold) {
  return mix64(seed ^ mix64(index)) < threshold;
}

}  // namespace histpol::ag::detail

namespace histpol::ag::detail {

// Attention-probability dropout on one row of probabilities p[0, n): out[j] = p[j] / (1 - rate)
// or 0, where element j's mask bit is that of global index first + j.
template <class T>
void drop_row(const T* p, T* out, int64_t n, uint64_t seed, uint64_t first, uint64_t threshold,
              T keep_scale) {
  for (int64_t j = 0; j < n; ++j) {
    out[j] = is_dropped(seed, first + static_cast<uint64_t>(j), threshold) ? T(0)
                                                                           : p[j] * keep_scale;
  }
}

// The score gradient of one softmax row followed by dropout, in place: on entry ds holds
// dL/dp' (the gradient w.r.t. the dropped probabilities d = mask * p / (1 - rate)); on exit
// dL/ds * score_scale. Since p_j dL/dp_j = d_j dL/dp'_j, the mask itself is not needed:
// ds_j = (d_j g_j - p_j sum_l d_l g_l) * score_scale.
template <class T>
void dropped_softmax_backward_row(const T* p, const T* d, T* ds, int64_t n, T score_scale) {
  T dot = 0;
  for (int64_t j = 0; j < n; ++j) dot += ds[j] * d[j];
  for (int64_t j = 0; j < n; ++j) ds[j] = (d[j] * ds[j] - p[j] * dot) * score_scale;
}

}  // namespace histpol::ag::detail
