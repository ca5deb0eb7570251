// Forward values of ops against hand-computed results, masks, and determinism.
#include <gtest/gtest.h>

#include <cmath>

#include "libcore/autograd/gemm_kernel.hpp"
#include "libcore/autograd/parallel.hpp"
#include "test_util.hpp"

namespace histpol::ag {
namespace {

using testing::random_tensor;

TEST(OpsForward, GeluMatchesTorchValues) {
  Var x(Tensor::from_values({3}, {-1.0, 0.0, 2.0}, DType::kF64));
  const auto y = gelu(x).data().to_vector();
  EXPECT_NEAR(y[0], -0.15865525393145707, 1e-12);  // torch.nn.functional.gelu(-1.)
  EXPECT_NEAR(y[1], 0.0, 1e-12);
  EXPECT_NEAR(y[2], 1.9544997361036416, 1e-12);
}

TEST(OpsForward, MishAndItsDerivativeMatchTheLongDoubleFormulaFromMinus100To100) {
  // mish(x) = x tanh(log(1 + e^x)), d/dx = tanh(sp) + x (1 - tanh(sp)^2) sigmoid(x), in long
  // double, against the one-exp form in float and double: the tails, the x = 20 switch, zero.
  std::vector<double> xs = {-100, -40, -20.5, -5, -1, -1e-3, 0, 1e-3, 0.5, 1, 3, 19.9, 20, 20.1, 44, 60, 100};
  for (double x = -8; x <= 8; x += 0.37) xs.push_back(x);
  for (DType dtype : {DType::kF32, DType::kF64}) {
    Var v(Tensor::from_values({static_cast<int64_t>(xs.size())}, xs, dtype), true);
    const Var y = mish(v);
    sum(y).backward();
    const auto got = y.data().to_vector(), grad = v.grad().to_vector();
    const double tol = dtype == DType::kF32 ? 2e-6 : 1e-13;
    for (size_t i = 0; i < xs.size(); ++i) {
      const long double x = static_cast<long double>(static_cast<float>(xs[i]) == xs[i] || dtype == DType::kF64 ? xs[i] : static_cast<float>(xs[i]));
      const long double t = std::tanh(std::log1p(std::exp(x))), sig = 1 / (1 + std::exp(-x));
      const long double want = x * t, dwant = t + x * (1 - t * t) * sig;
      EXPECT_NEAR(got[i], static_cast<double>(want), tol * std::max<double>(1, std::abs(static_cast<double>(want)))) << xs[i];
      EXPECT_NEAR(grad[i], static_cast<double>(dwant), tol * std::max<double>(1, std::abs(static_cast<double>(dwant)))) << xs[i];
    }
  }
}

TEST(OpsForward, CrossEntropyMatchesHandComputation) {
  Var logits(Tensor::from_values({2, 3}, {1, 2, 3, 0, 0, 0}, DType::kF64));
  Tensor target = Tensor::from_indices({2}, {2, 1});
  const double l0 = std::log(std::exp(1) + std::exp(2) + std::exp(3)) - 3;
  const double l1 = std::log(3.0);
  EXPECT_NEAR(cross_entropy(logits, target).item(), (l0 + l1) / 2, 1e-12);
}

TEST(OpsForward, Conv2dMatchesDirectSum) {
  Tensor x = random_tensor({1, 2, 4, 4}, 1), w = random_tensor({1, 2, 3, 3}, 2);
  Var y = conv2d(Var(x), Var(w), Var(), 1, 1);
  ASSERT_EQ(y.shape(), (Shape{1, 1, 4, 4}));
  // Output pixel (1, 2) is an interior 3x3 window.
  double s = 0;
  for (int c = 0; c < 2; ++c)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) s += x.at(c * 16 + i * 4 + (1 + j)) * w.at(c * 9 + i * 3 + j);
  EXPECT_NEAR(y.data().at(1 * 4 + 2), s, 1e-12);
}

TEST(OpsForward, AttentionIgnoresPaddedKeysAndFutureKeys) {
  Tensor q = random_tensor({1, 1, 3, 2}, 3), k = random_tensor({1, 1, 3, 2}, 4);
  Tensor v = Tensor::from_values({1, 1, 3, 2}, {1, 1, 2, 2, 100, 100}, DType::kF64);
  Tensor pad = Tensor::from_values({1, 3}, {0, 0, 1}, DType::kU8);
  const auto o = scaled_dot_product_attention(Var(q), Var(k), Var(v), pad).data().to_vector();
  for (double x : o) EXPECT_LT(x, 2.0 + 1e-12);  // key 2 (value 100) never contributes
  const auto c = scaled_dot_product_attention(Var(q), Var(k), Var(v), Tensor(), true)
                     .data().to_vector();
  EXPECT_NEAR(c[0], 1.0, 1e-12);  // query 0 sees key 0 only
  Tensor all = Tensor::from_values({1, 3}, {1, 1, 1}, DType::kU8);
  for (double x : scaled_dot_product_attention(Var(q), Var(k), Var(v), all).data().to_vector())
    EXPECT_EQ(x, 0.0);
}

TEST(OpsForward, DropoutIsSeededAndUnbiased) {
  Var x(Tensor::full({100000}, 1.0));
  const auto a = dropout(x, 0.25, 7).data().to_vector();
  const auto b = dropout(x, 0.25, 7).data().to_vector();
  EXPECT_EQ(a, b);
  double s = 0;
  int zeros = 0;
  for (double v : a) s += v, zeros += v == 0;
  EXPECT_NEAR(s / 100000, 1.0, 0.02);
  EXPECT_NEAR(zeros / 100000.0, 0.25, 0.01);
  EXPECT_NE(dropout(x, 0.25, 8).data().to_vector(), a);
}

TEST(OpsForward, ResultsAreBitIdenticalAcrossRunsAndThreadCounts) {
  // Large enough that GEMMs and element-wise loops are split into parallel chunks.
  auto run = [] {
    Var x(random_tensor({512, 96}, 5, -1, 1, DType::kF32), true);
    Var w(random_tensor({384, 96}, 6, -1, 1, DType::kF32), true);
    Var y = layer_norm(gelu(linear(x, w, Var())), Var(), Var());
    Var qkv = reshape(y, {8, 64, 384});
    Var o = multi_head_attention(qkv, 0, qkv, 128, qkv, 256, 4, 32, Tensor(), true);
    sum(softmax(o) * o).backward();
    std::vector<double> out = w.grad().to_vector();
    for (double v : x.grad().to_vector()) out.push_back(v);
    return out;
  };
  const auto first = run();
  EXPECT_EQ(run(), first);
  set_num_threads(1);
  const auto one = run();
  set_num_threads(2);
  EXPECT_EQ(run(), first);
  // Chunk boundaries never depend on the thread count, so even 1 vs 2 threads agree bitwise.
  EXPECT_EQ(one, first);
}

TEST(OpsForward, AttentionDropoutMaskIsSeededScaledAndThreadCountIndependent) {
  // q = k = 0 makes every probability 1/Lk; v = identity per head makes the output the dropped
  // probabilities themselves.
  const int64_t B = 4, H = 2, L = 64;
  Var q(Tensor::zeros({B, H, L, L}, DType::kF32));
  Tensor eye = Tensor::zeros({B, H, L, L}, DType::kF32);
  for (int64_t bh = 0; bh < B * H; ++bh)
    for (int64_t i = 0; i < L; ++i) eye.data<float>()[(bh * L + i) * L + i] = 1.0f;
  Var v(eye);
  const double p = 0.25;
  const auto run = [&] { return scaled_dot_product_attention(q, q, v, Tensor(), false, 0.0, p, 9); };
  const auto out = run().data().to_vector();
  int64_t zeros = 0;
  for (double x : out) {
    if (x == 0) {
      ++zeros;
    } else {
      ASSERT_NEAR(x, 1.0 / (L * (1 - p)), 1e-6);
    }
  }
  EXPECT_NEAR(static_cast<double>(zeros) / static_cast<double>(out.size()), p, 0.01);
  set_num_threads(1);
  const auto one = run().data().to_vector();
  set_num_threads(2);
  EXPECT_EQ(one, out);
  EXPECT_NE(scaled_dot_product_attention(q, q, v, Tensor(), false, 0.0, p, 10).data().to_vector(),
            out);
  // p = 0 is exactly the attention without dropout.
  EXPECT_EQ(scaled_dot_product_attention(q, q, v, Tensor(), false, 0.0, 0.0, 9).data().to_vector(),
            scaled_dot_product_attention(q, q, v).data().to_vector());
}

TEST(OpsForward, PackedAttentionDropsTheSameProbabilitiesAsTheSplitHeadOp) {
  Var qkv(random_tensor({3, 40, 48}, 21, -1, 1, DType::kF32), true);
  auto heads = [&](int64_t col) {
    return permute(reshape(slice(qkv, 2, col, col + 16), {3, 40, 4, 4}), {0, 2, 1, 3});
  };
  auto run = [&] {
    return multi_head_attention(qkv, 0, qkv, 16, qkv, 32, 4, 4, Tensor(), true, 0.0, 0.3, 123);
  };
  Var ref = scaled_dot_product_attention(heads(0), heads(16), heads(32), Tensor(), true, 0.0,
                                         0.3, 123);
  const auto want = reshape(permute(ref, {0, 2, 1, 3}), {3, 40, 16}).data().to_vector();
  const auto got = run().data().to_vector();
  for (size_t i = 0; i < got.size(); ++i) ASSERT_NEAR(got[i], want[i], 1e-5);
  sum(run() * run()).backward();
  const auto grad2 = qkv.grad().to_vector();
  qkv.zero_grad();
  set_num_threads(1);
  EXPECT_EQ(run().data().to_vector(), got);
  sum(run() * run()).backward();
  set_num_threads(2);
  EXPECT_EQ(qkv.grad().to_vector(), grad2);
}

TEST(OpsForward, ShapeErrorsAreReported) {
  Var a(Tensor::zeros({2, 3})), b(Tensor::zeros({4, 5}));
  EXPECT_THROW(matmul(a, b), Error);
  EXPECT_THROW(add(a, b), Error);
  EXPECT_THROW(concat({a, b}, 0), Error);
  EXPECT_THROW(embedding(a, Tensor::from_indices({1}, {2})), Error);
  EXPECT_THROW(cross_entropy(a, Tensor::from_indices({2}, {0, 3})), Error);
}

}  // namespace
}  // namespace histpol::ag

namespace histpol::ag {
namespace {

// The parallel GEMM paths (split rows, split columns, split k) against a naive product, for
// every transpose combination, overwriting and accumulating.
TEST(Gemm, EveryParallelPathMatchesANaiveProduct) {
  struct Case { int64_t m, n, k; };
  for (const Case c : {Case{300, 200, 100}, Case{40, 500, 300}, Case{32, 48, 8000}}) {
    const Tensor a = testing::random_tensor({c.m * c.k}, 1);
    const Tensor b = testing::random_tensor({c.k * c.n}, 2);
    for (int ta = 0; ta < 2; ++ta) {
      for (int tb = 0; tb < 2; ++tb) {
        std::vector<double> want(static_cast<size_t>(c.m * c.n), 0.5);
        for (int64_t i = 0; i < c.m; ++i)
          for (int64_t j = 0; j < c.n; ++j) {
            double s = 0;
            for (int64_t p = 0; p < c.k; ++p) {
              const double av = ta ? a.at(p * c.m + i) : a.at(i * c.k + p);
              const double bv = tb ? b.at(j * c.k + p) : b.at(p * c.n + j);
              s += av * bv;
            }
            want[i * c.n + j] += s;
          }
        for (bool accumulate : {false, true}) {
          std::vector<double> got(static_cast<size_t>(c.m * c.n), 0.5);
          gemm<double>(ta, tb, c.m, c.n, c.k, a.data<double>(), b.data<double>(), got.data(),
                       accumulate);
          for (size_t i = 0; i < got.size(); ++i) {
            ASSERT_NEAR(got[i], want[i] - (accumulate ? 0.0 : 0.5), 1e-9)
                << c.m << "x" << c.n << "x" << c.k << " ta" << ta << " tb" << tb;
          }
        }
      }
    }
  }
}

}  // namespace
}  // namespace histpol::ag

namespace histpol::ag {
namespace {

// The float32 kernel (gemm_kernel.hpp) on edge tiles (m, n not multiples of 12 and 32), k
// spanning several k blocks, every transpose, accumulation, and strided blocks.
TEST(Gemm, Float32MatchesANaiveProductOnEdgesAndStrides) {
  struct Case { int64_t m, n, k; };
  for (const Case c : {Case{1, 1, 1}, Case{13, 33, 7}, Case{12, 32, 256}, Case{25, 70, 513},
                       Case{300, 200, 100}, Case{32, 48, 8000}, Case{150, 3100, 20}}) {
    const int64_t pad = 3;  // extra row stride of every operand in the strided calls
    for (int ta = 0; ta < 2; ++ta) {
      for (int tb = 0; tb < 2; ++tb) {
        const int64_t ar = ta ? c.k : c.m, ac = ta ? c.m : c.k;
        const int64_t br = tb ? c.n : c.k, bc = tb ? c.k : c.n;
        const int64_t lda = ac + pad, ldb = bc + pad, ldc = c.n + pad;
        const Tensor a = testing::random_tensor({ar * lda}, 11, -1, 1, DType::kF32);
        const Tensor b = testing::random_tensor({br * ldb}, 12, -1, 1, DType::kF32);
        const float* pa = a.data<float>();
        const float* pb = b.data<float>();
        std::vector<double> want(static_cast<size_t>(c.m * c.n));
        for (int64_t i = 0; i < c.m; ++i)
          for (int64_t j = 0; j < c.n; ++j) {
            double s = 0;
            for (int64_t p = 0; p < c.k; ++p) {
              s += static_cast<double>(ta ? pa[p * lda + i] : pa[i * lda + p]) *
                   (tb ? pb[j * ldb + p] : pb[p * ldb + j]);
            }
            want[i * c.n + j] = s;
          }
        const double tol = 2e-6 * static_cast<double>(c.k) + 1e-6;
        for (bool accumulate : {false, true}) {
          std::vector<float> strided(static_cast<size_t>(c.m * ldc), 0.5f);
          gemm_strided<float>(ta, tb, c.m, c.n, c.k, pa, lda, pb, ldb, strided.data(), ldc,
                              accumulate);
          for (int64_t i = 0; i < c.m; ++i)
            for (int64_t j = 0; j < c.n; ++j) {
              ASSERT_NEAR(strided[i * ldc + j], want[i * c.n + j] + (accumulate ? 0.5 : 0.0), tol)
                  << c.m << "x" << c.n << "x" << c.k << " ta" << ta << " tb" << tb;
            }
          for (int64_t i = 0; i < c.m; ++i)  // the padding between rows is untouched
            for (int64_t j = c.n; j < ldc; ++j) ASSERT_EQ(strided[i * ldc + j], 0.5f);
        }
        // The contiguous, possibly parallel entry point, on packed copies of the operands.
        std::vector<float> ad(static_cast<size_t>(ar * ac)), bd(static_cast<size_t>(br * bc));
        for (int64_t r = 0; r < ar; ++r) std::copy_n(pa + r * lda, ac, ad.data() + r * ac);
        for (int64_t r = 0; r < br; ++r) std::copy_n(pb + r * ldb, bc, bd.data() + r * bc);
        std::vector<float> got(static_cast<size_t>(c.m * c.n), 0.25f), one = got;
        gemm<float>(ta, tb, c.m, c.n, c.k, ad.data(), bd.data(), got.data(), true);
        set_num_threads(1);
        gemm<float>(ta, tb, c.m, c.n, c.k, ad.data(), bd.data(), one.data(), true);
        set_num_threads(2);
        for (size_t i = 0; i < got.size(); ++i) {
          ASSERT_NEAR(got[i], want[i] + 0.25, tol);
          // Histpol's kernel sums each element in an order fixed by k alone (Eigen's blocking,
          // the fallback, also depends on the block shape).
          if (detail::have_fast_sgemm()) ASSERT_EQ(got[i], one[i]) << "1 and 2 threads differ at " << i;
        }
      }
    }
  }
}

}  // namespace
}  // namespace histpol::ag
