// histpol's own float32 GEMM: BLIS-style packing and a 12 x 32 AVX-512 register tile. It is
// about 1.5-2x faster than Eigen 3.4's GEMM (a 48 x 4 tile) on the training shapes; parallel.cpp
// uses it for every float product when the build targets AVX-512, and Eigen otherwise.
#pragma once

#include <cstdint>

#include "libcore/autograd/parallel.hpp"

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

// The register tile: MR rows of C by NR columns.
constexpr int64_t kSgemmMR = 12, kSgemmNR = 32;

// Fills packed panels of an operand that is never stored as a matrix (a convolution's implicit
// im2col, or a gradient read in NCHW order): pack(first, count, p0, kc, dst) writes op(A) rows
// [first, first + count) of k range [p0, p0 + kc) as MR-tall panels (dst[r * MR * kc + p * MR +
// i] = op(A)[first + r * MR + i, p0 + p]; rows past count are not read), or op(B) columns
// [first, first + count) as NR-wide panels (dst[r * NR * kc + p * NR + j] = op(B)[p0 + p,
// first + r * NR + j]; columns past count must be written, as zeros).
using PanelPacker = FunctionRef<void(int64_t first, int64_t count, int64_t p0, int64_t kc,
                                     float* dst)>;

// A packed whole, once, for products that reuse it (a convolution's weight): k block by k block,
// each holding every row panel. packed_a_floats(m, k) floats.
int64_t packed_a_floats(int64_t m, int64_t k);
void pack_a_all(bool trans_a, const float* a, int64_t lda, int64_t m, int64_t k, float* packed);

// sgemm on packed operands: A from pack_a_all (packed_a) or, when packed_a is null, from
// pack_a; B from pack_b. Same kernels, k blocks and per-element summation order as sgemm.
void sgemm_panels(int64_t m, int64_t n, int64_t k, const float* packed_a,
                  const PanelPacker* pack_a, PanelPacker pack_b, float* c, int64_t ldc,
                  bool accumulate);

// sgemm with op(B) from pack_b_all and op(A) from pack_a (an implicit operand: the NHWC
// convolution's im2col rows). Same kernels, k blocks and per-element summation order as sgemm.
void sgemm_prepacked_b(int64_t m, int64_t n, int64_t k, PanelPacker pack_a,
                       const float* packed_b, float* c, int64_t ldc, bool accumulate);

// dst[p * width + r] = src[r * ld + p] for r < rows, p < kc: the transposing copy that packs a
// k-contiguous operand into panels (width MR or NR), through SIMD registers.
void pack_transposed(const float* src, int64_t ld, int64_t rows, int64_t kc, float* dst,
                     int64_t width);

// The k block of sgemm: a k-split GEMM that cuts k at multiples of this reproduces sgemm's
// per-element summation order only if it adds its partial sums the same way.
constexpr int64_t kSgemmKBlock = 256;

}  // namespace histpol::ag::detail
