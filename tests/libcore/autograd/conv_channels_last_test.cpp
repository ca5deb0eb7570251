// The channels-last convolution (ops.hpp conv2d_channels_last, conv_nhwc.cpp with NHWC output,
// its fused bias + ReLU epilogue and mask, and the im2col matrix of few-channel layers) against
// its reference composition to_channels_last(relu(conv2d(to_channels_first(x)))) (im2col, itself
// Jacobian-checked in float64); the layout transposes; determinism across thread counts; and an
// allocation-free steady state.
#include <gtest/gtest.h>

#include <vector>

#include "libcore/autograd/conv_kernel.hpp"
#include "libcore/autograd/parallel.hpp"
#include "libcore/autograd/storage.hpp"
#include "conv_test_util.hpp"

namespace histpol::ag {
namespace {

using testing::ConvResult;
using testing::expect_near;
using testing::leaf;
using testing::random_tensor;

struct CaseCL {
  Shape x;  // [N, H, W, C]
  Shape w;  // [O, C, KH, KW]
  int64_t stride, padding;
  bool bias, relu;
};

// Forward and all three gradients of sum(conv2d_channels_last(x, w, b) * r) in float32 on path.
ConvResult run_cl(const CaseCL& c, detail::ConvPath path, bool x_grad = true, uint32_t seed = 41,
                  bool w_grad = true) {
  detail::set_conv_path(path);
  Var x(random_tensor(c.x, seed, -1, 1, DType::kF32), x_grad);
  Var w(random_tensor(c.w, seed + 1, -1, 1, DType::kF32), w_grad);
  Var b = c.bias ? Var(random_tensor({c.w[0]}, seed + 2, -1, 1, DType::kF32), true) : Var();
  Var y = conv2d_channels_last(x, w, b, c.stride, c.padding, c.relu);
  Var r(random_tensor(y.shape(), seed + 3, -1, 1, DType::kF32));
  sum(y * r).backward();
  detail::set_conv_path(detail::ConvPath::kAuto);
  return {y.data().to_vector(), x_grad ? x.grad().to_vector() : std::vector<double>{},
          w_grad ? w.grad().to_vector() : std::vector<double>{},
          c.bias ? b.grad().to_vector() : std::vector<double>{}};
}

bool have_kernels() {
  detail::set_conv_path(detail::ConvPath::kAuto);
  return detail::use_channels_last_conv();
}

TEST(ConvChannelsLast, MatchesReferenceOnEdgeGeometries) {
  if (!have_kernels()) GTEST_SKIP() << "no AVX-512 kernel in this build";
  const std::vector<CaseCL> cases = {
      {{2, 9, 11, 3}, {5, 3, 3, 3}, 1, 1, true, true},      // RGB: the im2col-matrix path
      {{3, 20, 20, 3}, {32, 3, 3, 3}, 2, 1, true, true},    // the CNN's stem
      {{2, 7, 5, 8}, {7, 8, 5, 3}, 3, 2, false, true},      // C = 8, rectangular, stride 3
      {{2, 10, 10, 32}, {64, 32, 3, 3}, 2, 1, true, true},  // a deep layer
      {{2, 10, 10, 32}, {64, 32, 3, 3}, 2, 1, true, false}, // no ReLU
      {{4, 6, 6, 48}, {40, 48, 3, 3}, 2, 1, false, true},   // panels straddle two taps, no bias
      {{5, 2, 2, 16}, {13, 16, 3, 3}, 2, 1, true, true},    // one output pixel a sample, O = 13
      {{2, 8, 8, 36}, {9, 36, 1, 1}, 1, 0, true, false},    // 1x1
      {{1, 5, 5, 300}, {33, 300, 3, 3}, 1, 1, true, true},  // C > 256: a tap spans k blocks
      {{3, 13, 9, 64}, {130, 64, 3, 3}, 2, 1, true, true},  // O = 130: partial panels
      {{2, 4, 4, 8}, {7, 8, 4, 4}, 1, 3, true, true},       // padding 3 > half the kernel
      {{2, 12, 12, 128}, {256, 128, 3, 3}, 2, 1, true, true},  // short weight reduction
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(shape_str(c.x) + " * " + shape_str(c.w) + " stride " + std::to_string(c.stride) +
                 " pad " + std::to_string(c.padding) + (c.relu ? " relu" : ""));
    const ConvResult want = run_cl(c, detail::ConvPath::kIm2col);
    const ConvResult got = run_cl(c, detail::ConvPath::kAuto);
    expect_near(got.y, want.y, 1e-6, "y");
    expect_near(got.dx, want.dx, 1e-5, "dx");
    expect_near(got.dw, want.dw, 1e-5, "dw");
    expect_near(got.db, want.db, 1e-5, "db");
  }
}

TEST(ConvChannelsLast, ReluZeroesTheOutputAndItsGradient) {
  if (!have_kernels()) GTEST_SKIP() << "no AVX-512 kernel in this build";
  // A bias of -100 puts every pre-activation below zero: the output and every gradient vanish.
  Var x(random_tensor({2, 6, 6, 16}, 3, -1, 1, DType::kF32), true);
  Var w(random_tensor({8, 16, 3, 3}, 4, -0.1, 0.1, DType::kF32), true);
  Var b(Tensor::full({8}, -100.0, DType::kF32), true);
  Var y = conv2d_channels_last(x, w, b, 1, 1, true);
  sum(y).backward();
  for (double v : y.data().to_vector()) ASSERT_EQ(v, 0.0);
  for (const Var* v : {&x, &w, &b})
    for (double g : v->grad().to_vector()) ASSERT_EQ(g, 0.0);
}

TEST(ConvChannelsLast, WithoutInputGradient) {
  if (!have_kernels()) GTEST_SKIP() << "no AVX-512 kernel in this build";
  for (const CaseCL& c : {CaseCL{{2, 9, 9, 32}, {32, 32, 3, 3}, 2, 1, true, true},
                          CaseCL{{2, 16, 16, 3}, {32, 3, 3, 3}, 2, 1, true, true}}) {
    const ConvResult want = run_cl(c, detail::ConvPath::kIm2col, false);
    const ConvResult got = run_cl(c, detail::ConvPath::kAuto, false);
    expect_near(got.y, want.y, 1e-6, "y");
    expect_near(got.dw, want.dw, 1e-5, "dw");
    expect_near(got.db, want.db, 1e-5, "db");
  }
}

TEST(ConvChannelsLast, FrozenWeight) {
  if (!have_kernels()) GTEST_SKIP() << "no AVX-512 kernel in this build";
  // No weight gradient: the bias gradient and the ReLU's mask take their own paths.
  for (const CaseCL& c : {CaseCL{{2, 9, 9, 32}, {40, 32, 3, 3}, 2, 1, true, true},
                          CaseCL{{2, 9, 9, 32}, {40, 32, 3, 3}, 1, 1, true, false}}) {
    const ConvResult want = run_cl(c, detail::ConvPath::kIm2col, true, 43, false);
    const ConvResult got = run_cl(c, detail::ConvPath::kAuto, true, 43, false);
    expect_near(got.y, want.y, 1e-6, "y");
    expect_near(got.dx, want.dx, 1e-5, "dx");
    expect_near(got.db, want.db, 1e-5, "db");
  }
}

TEST(ConvChannelsLast, ForwardBitIdenticalToTheReference) {
  if (!have_kernels()) GTEST_SKIP() << "no AVX-512 kernel in this build";
  // The same k order and k blocks as the im2col GEMM, the same bias add, then max(., 0).
  for (const CaseCL& c : {CaseCL{{4, 12, 12, 64}, {128, 64, 3, 3}, 2, 1, true, true},
                          CaseCL{{4, 24, 24, 3}, {32, 3, 3, 3}, 2, 1, true, true}}) {
    EXPECT_EQ(run_cl(c, detail::ConvPath::kAuto).y, run_cl(c, detail::ConvPath::kIm2col).y);
  }
}

TEST(ConvChannelsLast, BitIdenticalAcrossRunsAndThreadCounts) {
  for (const CaseCL& c : {CaseCL{{32, 24, 24, 32}, {64, 32, 3, 3}, 2, 1, true, true},
                          CaseCL{{16, 48, 48, 3}, {32, 3, 3, 3}, 2, 1, true, true}}) {
    const ConvResult first = run_cl(c, detail::ConvPath::kAuto);
    set_num_threads(1);
    const ConvResult one = run_cl(c, detail::ConvPath::kAuto);
    set_num_threads(2);
    const ConvResult again = run_cl(c, detail::ConvPath::kAuto);
    for (const ConvResult* r : {&one, &again}) {
      EXPECT_EQ(r->y, first.y);
      EXPECT_EQ(r->dx, first.dx);
      EXPECT_EQ(r->dw, first.dw);
      EXPECT_EQ(r->db, first.db);
    }
  }
}

TEST(ConvChannelsLast, SteadyStateStepTakesNoNewBuffers) {
  if (!have_kernels()) GTEST_SKIP() << "no AVX-512 kernel in this build";
  for (const CaseCL& c : {CaseCL{{8, 24, 24, 32}, {64, 32, 3, 3}, 2, 1, true, true},
                          CaseCL{{8, 6, 6, 128}, {256, 128, 3, 3}, 2, 1, true, true},
                          CaseCL{{8, 32, 32, 3}, {32, 3, 3, 3}, 2, 1, true, true}}) {
    run_cl(c, detail::ConvPath::kAuto);  // warm-up: the pool and the thread scratch grow
    const PoolStats before = pool_stats();
    run_cl(c, detail::ConvPath::kAuto);
    EXPECT_EQ(pool_stats().system_allocations, before.system_allocations);
  }
}

TEST(ConvChannelsLast, LayoutTransposesArePermutes) {
  // C = 3 takes the interleaving kernel (pixel counts below, at and past its 16-pixel windows);
  // C = 5 and 32 the tiled transposes.
  for (const Shape& s : {Shape{2, 3, 5, 7}, Shape{1, 3, 4, 4}, Shape{2, 3, 9, 11},
                         Shape{2, 5, 6, 3}, Shape{2, 32, 5, 9}}) {
    for (DType dt : {DType::kF32, DType::kF64}) {
      Var x(random_tensor(s, 7, -1, 1, dt));
      EXPECT_EQ(to_channels_last(x).data().to_vector(), permute(x, {0, 2, 3, 1}).data().to_vector());
      Var nhwc(random_tensor({s[0], s[2], s[3], s[1]}, 8, -1, 1, dt));
      EXPECT_EQ(to_channels_first(nhwc).data().to_vector(),
                permute(nhwc, {0, 3, 1, 2}).data().to_vector());
    }
  }
}

TEST(ConvChannelsLast, JacobianInFloat64) {
  // float64 runs the reference composition; this checks that composition, the transposes'
  // gradients and the pooling.
  Var x = leaf({2, 5, 4, 2}, 51), w = leaf({3, 2, 3, 3}, 52), b = leaf({3}, 53);
  EXPECT_GRADCHECK((std::vector<Var>{x, w, b}),
                   [&] { return conv2d_channels_last(x, w, b, 1, 1, true); });
  EXPECT_GRADCHECK((std::vector<Var>{x, w}),
                   [&] { return conv2d_channels_last(x, w, Var(), 2, 0, false); });
  EXPECT_GRADCHECK((std::vector<Var>{x}), [&] { return global_avg_pool_channels_last(x); });
  Var nchw = leaf({2, 3, 2, 5}, 54);
  EXPECT_GRADCHECK((std::vector<Var>{nchw}), [&] { return to_channels_last(nchw); });
  EXPECT_GRADCHECK((std::vector<Var>{x}), [&] { return to_channels_first(x); });
}

TEST(ConvChannelsLast, RejectsMismatchedShapes) {
  Var x(Tensor::zeros({1, 4, 4, 3}, DType::kF32));
  Var w(Tensor::zeros({2, 4, 3, 3}, DType::kF32));  // C = 4, not 3
  EXPECT_THROW(conv2d_channels_last(x, w, Var(), 1, 1), Error);
  Var w3(Tensor::zeros({2, 3, 7, 7}, DType::kF32));  // larger than the padded input
  EXPECT_THROW(conv2d_channels_last(x, w3, Var(), 1, 1), Error);
}

}  // namespace
}  // namespace histpol::ag
