// histpol's own float32 GEMM: BLIS-style packing and a 12 x 32 AVX-512 register tile. It is
// about 1.5-2x faster than Eigen 3.4's GEMM (a 48 x 4 tile) on the training shapes; parallel.cpp
// uses it for every float product when the build targets AVX-512, and Eigen otherwise.
#pragma once

#include <cstdint>

namespace histpol::ag::detail {

// True when sgemm below is compiled in (the build targets AVX-512F).
bool have_fast_sgemm();

// C[m,n] (+)= op(A) op(B) on row-major strided blocks, on the calling thread. Each element of C
// is summed in a fixed order that depends only on k (fixed-size k blocks, each summed
// front to back), never on m, n or where C was split, so splitting C across threads gives
// bit-identical results.
void sgemm(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, const float* a,
           int64_t lda, const float* b, int64_t ldb, float* c, int64_t ldc, bool accumulate);

// B packed once for several row blocks of one product (the parallel GEMM splits C by rows, and
// each block would otherwise pack all of B again). packed_b_floats(n, k) floats hold op(B)
// [k x n]; pack_b_all fills them, in parallel when called as chunks: k blocks
// [block_begin, block_end) of kSgemmKBlock rows each.
int64_t packed_b_floats(int64_t n, int64_t k);
void pack_b_all(bool trans_b, const float* b, int64_t ldb, int64_t n, int64_t k,
                int64_t block_begin, int64_t block_end, float* packed);
// sgemm with op(B) from pack_b_all; identical results to sgemm.
void sgemm_prepacked(bool trans_a, int64_t m, int64_t n, int64_t k, const float* a, int64_t lda,
                     const float* packed_b, float* c, int64_t ldc, bool accumulate);

// The k block of sgemm: a k-split GEMM that cuts k at multiples of this reproduces sgemm's
// per-element summation order only if it adds its partial sums the same way.
constexpr int64_t kSgemmKBlock = 256;

}  // namespace histpol::ag::detail
