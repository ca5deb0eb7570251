// A shape seen as [outer, n, inner] around one dimension, so one loop nest serves every axis of
// a reduction, a softmax or a concatenation.
#pragma once

#include <cstdint>

#include "libcore/autograd/shape.hpp"

namespace histpol::ag::detail {

struct Axis {
  int64_t outer = 1, n = 1, inner = 1;
};

inline Axis split_axis(const Shape& s, int64_t dim) {
  Axis a;
  for (int64_t i = 0; i < dim; ++i) a.outer *= s[i];
  a.n = s[dim];
  for (size_t i = dim + 1; i < s.size(); ++i) a.inner *= s[i];
  return a;
}

}  // namespace histpol::ag::detail
