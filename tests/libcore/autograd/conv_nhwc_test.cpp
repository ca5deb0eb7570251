// The NHWC implicit-GEMM float32 convolution (conv_kernel.hpp, conv_nhwc.cpp) against the im2col
// path it replaces (itself Jacobian-checked in float64): padding on every side, strides 1-3,
// odd and rectangular sizes, channel counts that are and are not multiples of the 32-wide
// panels, taps split across k blocks, one pixel per sample, conv1d, a layer without an input
// gradient, and bit-identity across runs and thread counts.
#include <gtest/gtest.h>

#include <cmath>

#include "libcore/autograd/conv_kernel.hpp"
#include "libcore/autograd/parallel.hpp"
#include "libcore/autograd/storage.hpp"
#include "conv_test_util.hpp"

namespace histpol::ag {
namespace {

using testing::ConvCase;
using testing::ConvResult;
using testing::expect_near;
using testing::run_conv;

void expect_matches_im2col(const ConvCase& c, bool one_d = false, bool x_grad = true) {
  const ConvResult want = run_conv(c, detail::ConvPath::kIm2col, one_d, x_grad);
  const ConvResult got = run_conv(c, detail::ConvPath::kNhwc, one_d, x_grad);
  expect_near(got.y, want.y, 1e-6, "y");
  expect_near(got.dx, want.dx, 1e-5, "dx");
  expect_near(got.dw, want.dw, 1e-5, "dw");
  expect_near(got.db, want.db, 1e-5, "db");
}

TEST(ConvNhwc, MatchesIm2colOnEdgeGeometries) {
  if (!detail::use_nhwc_conv(1000)) GTEST_SKIP() << "no AVX-512 kernel in this build";
  const std::vector<ConvCase> cases = {
      {{2, 3, 9, 11}, {5, 3, 3, 3}, 1, 1, true},       // stride 1, odd sizes, C = 3
      {{3, 32, 10, 10}, {64, 32, 3, 3}, 2, 1, true},   // the CNN's layers: C a panel multiple
      {{2, 20, 7, 5}, {3, 20, 5, 3}, 3, 2, false},     // stride 3, rectangular kernel, wide pad
      {{4, 48, 6, 6}, {40, 48, 3, 3}, 2, 1, true},     // C = 48: panels straddle two taps
      {{5, 16, 2, 2}, {13, 16, 3, 3}, 2, 1, true},     // one output pixel a sample
      {{2, 36, 8, 8}, {9, 36, 1, 1}, 1, 0, false},     // 1x1
      {{1, 300, 5, 5}, {33, 300, 3, 3}, 1, 1, true},   // C > 256: a tap spans k blocks
      {{3, 64, 13, 9}, {130, 64, 3, 3}, 2, 1, true},   // O = 130: partial column panels
      {{2, 8, 4, 4}, {7, 8, 4, 4}, 1, 3, true},        // padding 3 > half the kernel
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(shape_str(c.x) + " * " + shape_str(c.w) + " stride " +
                 std::to_string(c.stride) + " pad " + std::to_string(c.padding));
    expect_matches_im2col(c);
  }
}

TEST(ConvNhwc, ForwardBitIdenticalToIm2colGemm) {
  if (!detail::use_nhwc_conv(1000)) GTEST_SKIP() << "no AVX-512 kernel in this build";
  // The same k order and k blocks as im2col's GEMM (which splits C, never k, at this shape),
  // and the same bias transpose.
  const ConvCase c{{4, 64, 12, 12}, {128, 64, 3, 3}, 2, 1, true};
  EXPECT_EQ(run_conv(c, detail::ConvPath::kNhwc).y, run_conv(c, detail::ConvPath::kIm2col).y);
}

TEST(ConvNhwc, Conv1dMatchesIm2col) {
  if (!detail::use_nhwc_conv(1000)) GTEST_SKIP() << "no AVX-512 kernel in this build";
  expect_matches_im2col({{3, 40, 37}, {24, 40, 5}, 2, 2, true}, true);
}

TEST(ConvNhwc, WithoutInputGradient) {
  if (!detail::use_nhwc_conv(1000)) GTEST_SKIP() << "no AVX-512 kernel in this build";
  expect_matches_im2col({{2, 32, 9, 9}, {32, 32, 3, 3}, 2, 1, true}, false, false);
}

TEST(ConvNhwc, AutoRunsItForDeepLayers) {
  if (!detail::use_nhwc_conv(1000)) GTEST_SKIP() << "no AVX-512 kernel in this build";
  EXPECT_TRUE(detail::use_nhwc_conv(32 * 9));
  EXPECT_FALSE(detail::use_nhwc_conv(3 * 9));  // the stem stays direct
  EXPECT_TRUE(detail::use_direct_conv(3 * 9));
}

TEST(ConvNhwc, BitIdenticalAcrossRunsAndThreadCounts) {
  // Big enough that every product is split across row blocks, samples and chunks.
  const ConvCase c{{32, 32, 24, 24}, {64, 32, 3, 3}, 2, 1, true};
  const ConvResult first = run_conv(c, detail::ConvPath::kNhwc);
  set_num_threads(1);
  const ConvResult one = run_conv(c, detail::ConvPath::kNhwc);
  set_num_threads(2);
  const ConvResult again = run_conv(c, detail::ConvPath::kNhwc);
  for (const ConvResult* r : {&one, &again}) {
    EXPECT_EQ(r->y, first.y);
    EXPECT_EQ(r->dx, first.dx);
    EXPECT_EQ(r->dw, first.dw);
    EXPECT_EQ(r->db, first.db);
  }
}

TEST(ConvNhwc, SteadyStateStepTakesNoNewBuffers) {
  if (!detail::use_nhwc_conv(1000)) GTEST_SKIP() << "no AVX-512 kernel in this build";
  // Both weight-gradient strategies: a long pixel reduction (k-split) and a short one.
  for (const ConvCase& c : {ConvCase{{8, 32, 24, 24}, {64, 32, 3, 3}, 2, 1, true},
                            ConvCase{{8, 128, 6, 6}, {256, 128, 3, 3}, 2, 1, true}}) {
    run_conv(c, detail::ConvPath::kNhwc);  // warm-up: the pool and the thread scratch grow
    const PoolStats before = pool_stats();
    run_conv(c, detail::ConvPath::kNhwc);
    EXPECT_EQ(pool_stats().system_allocations, before.system_allocations);
  }
}

}  // namespace
}  // namespace histpol::ag
