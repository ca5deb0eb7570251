// The direct float32 convolution (conv_kernel.hpp) against the im2col path it replaces, on
// geometries that exercise its edges: padding on every side, strides 1-3, odd sizes, one pixel
// per sample, several samples per column block, conv1d, and bit-identity across thread counts.
#include <gtest/gtest.h>

#include <cmath>

#include "libcore/autograd/conv_kernel.hpp"
#include "libcore/autograd/parallel.hpp"
#include "conv_test_util.hpp"

namespace histpol::ag {
namespace {

using testing::ConvCase;
using testing::ConvResult;
using testing::expect_near;

// The direct path or the im2col path on this file's inputs (seeds 11-14).
ConvResult run_conv(const ConvCase& c, bool direct, bool one_d = false) {
  return testing::run_conv(c, direct ? detail::ConvPath::kDirect : detail::ConvPath::kIm2col, one_d, true, 11);
}

TEST(ConvDirect, MatchesIm2colOnEdgeGeometries) {
  if (!detail::use_direct_conv(0)) GTEST_SKIP() << "no AVX-512 kernel in this build";
  const std::vector<ConvCase> cases = {
      {{2, 3, 9, 11}, {5, 3, 3, 3}, 1, 1, true},     // stride 1, odd sizes
      {{3, 4, 10, 10}, {7, 4, 3, 3}, 2, 1, true},    // stride 2 with padding (the CNN's layers)
      {{2, 2, 7, 5}, {3, 2, 5, 3}, 3, 2, false},     // stride 3, rectangular kernel, wide padding
      {{4, 16, 6, 6}, {40, 16, 3, 3}, 2, 1, true},   // 9 pixels a sample: many samples a block
      {{5, 8, 2, 2}, {13, 8, 3, 3}, 2, 1, true},     // one output pixel a sample
      {{2, 6, 8, 8}, {9, 6, 1, 1}, 1, 0, false},     // 1x1
      {{1, 300, 5, 5}, {33, 300, 3, 3}, 1, 1, true}, // K = 2700: several k blocks
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(shape_str(c.x) + " * " + shape_str(c.w) + " stride " +
                 std::to_string(c.stride) + " pad " + std::to_string(c.padding));
    const ConvResult want = run_conv(c, false), got = run_conv(c, true);
    expect_near(got.y, want.y, 1e-5, "y");
    expect_near(got.dx, want.dx, 1e-5, "dx");
    expect_near(got.dw, want.dw, 1e-5, "dw");
    expect_near(got.db, want.db, 1e-5, "db");
  }
}

TEST(ConvDirect, Conv1dMatchesIm2col) {
  if (!detail::use_direct_conv(0)) GTEST_SKIP() << "no AVX-512 kernel in this build";
  const ConvCase c{{3, 5, 37}, {6, 5, 5}, 2, 2, true};
  const ConvResult want = run_conv(c, false, true), got = run_conv(c, true, true);
  expect_near(got.y, want.y, 1e-5, "y");
  expect_near(got.dx, want.dx, 1e-5, "dx");
  expect_near(got.dw, want.dw, 1e-5, "dw");
  expect_near(got.db, want.db, 1e-5, "db");
}

TEST(ConvDirect, BitIdenticalAcrossRunsAndThreadCounts) {
  // Big enough that every product is split across samples and chunks.
  const ConvCase c{{32, 16, 24, 24}, {32, 16, 3, 3}, 2, 1, true};
  const ConvResult first = run_conv(c, true);
  set_num_threads(1);
  const ConvResult one = run_conv(c, true);
  set_num_threads(2);
  const ConvResult again = run_conv(c, true);
  for (const ConvResult* r : {&one, &again}) {
    EXPECT_EQ(r->y, first.y);
    EXPECT_EQ(r->dx, first.dx);
    EXPECT_EQ(r->dw, first.dw);
    EXPECT_EQ(r->db, first.db);
  }
}

}  // namespace
}  // namespace histpol::ag
