// Internal: NumPy broadcasting of two shapes and a strided walk over the broadcast result.
#pragma once

#include <algorithm>
#include <vector>

#include "libcore/autograd/parallel.hpp"
#include "libcore/autograd/tensor.hpp"

namespace histpol::ag::detail {

Shape broadcast_shapes(const Shape& a, const Shape& b);
// Element strides of `in` seen through `out`'s index space; 0 on broadcast dimensions. (Shape is
// reused as an inline array of strides.)
Shape broadcast_strides(const Shape& in, const Shape& out);

// Calls f(out_index, a_offset, b_offset) for every element of `out`, rows in parallel. The
// last dimension is the inner loop so the common bias-add case runs contiguously.
template <class F>
void for_each_broadcast(const Shape& out, const Shape& sa, const Shape& sb, F&& f) {
  const int64_t nd = static_cast<int64_t>(out.size());
  const int64_t inner = nd ? out[nd - 1] : 1;
  const int64_t rows = inner ? shape_numel(out) / inner : 0;
  const int64_t ia = nd ? sa[nd - 1] : 0, ib = nd ? sb[nd - 1] : 0;
  parallel_for(rows, std::max<int64_t>(1, kElementwiseGrain / std::max<int64_t>(inner, 1)),
               [&](int64_t r0, int64_t r1) {
                 for (int64_t r = r0; r < r1; ++r) {
                   int64_t oa = 0, ob = 0, rem = r;
                   for (int64_t d = nd - 2; d >= 0; --d) {
                     const int64_t idx = rem % out[d];
                     rem /= out[d];
                     oa += idx * sa[d];
                     ob += idx * sb[d];
                   }
                   const int64_t base = r * inner;
                   for (int64_t j = 0; j < inner; ++j) f(base + j, oa + j * ia, ob + j * ib);
                 }
               });
}

}  // namespace histpol::ag::detail
