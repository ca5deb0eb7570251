// Float64 Jacobian checks (backward vs central differences) for every differentiable op.
#include <gtest/gtest.h>

#include "test_util.hpp"

namespace histpol::ag {
namespace {

using testing::leaf;
using testing::random_tensor;

Tensor u8_mask(Shape shape, const std::vector<double>& v) {
  return Tensor::from_values(std::move(shape), v, DType::kU8);
}

TEST(OpsGradcheck, BroadcastingArithmetic) {
  Var a = leaf({2, 3, 4}, 1), b = leaf({3, 1}, 2), c = leaf({4}, 3, 0.5, 2.0);
  EXPECT_GRADCHECK((std::vector<Var>{a, b}), [&] { return add(a, b); });
  EXPECT_GRADCHECK((std::vector<Var>{a, b}), [&] { return sub(b, a); });
  EXPECT_GRADCHECK((std::vector<Var>{a, b}), [&] { return mul(a, b); });
  EXPECT_GRADCHECK((std::vector<Var>{a, c}), [&] { return div(a, c); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return a * 2.5 + 1.0; });
}

TEST(OpsGradcheck, UnaryMath) {
  Var a = leaf({2, 5}, 4), p = leaf({7}, 5, 0.3, 2.0);
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return exp(a); });
  EXPECT_GRADCHECK((std::vector<Var>{p}), [&] { return log(p); });
  EXPECT_GRADCHECK((std::vector<Var>{p}), [&] { return sqrt(p); });
  EXPECT_GRADCHECK((std::vector<Var>{p}), [&] { return pow_scalar(p, 2.7); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return tanh(a); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return sigmoid(a); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return neg(a); });
}

TEST(OpsGradcheck, Activations) {
  // Values kept away from ReLU's and abs's kink at 0, where the derivative is not defined.
  Var a = Var(Tensor::from_values({6}, {-1.3, -0.7, -0.2, 0.25, 0.9, 1.6}, DType::kF64), true);
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return relu(a); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return abs(a); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return gelu(a); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return gelu(a, true); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return silu(a); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return mish(a); });
}

TEST(OpsGradcheck, Reductions) {
  Var a = leaf({3, 4, 2}, 6);
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return sum(a); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return mean(a); });
  for (int64_t d = 0; d < 3; ++d) {
    EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return sum(a, d); });
    EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return mean(a, d, true); });
    EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return max(a, d); });
  }
}

TEST(OpsGradcheck, SegmentMaxWithAnEmptySegment) {
  Var a = leaf({7, 3}, 61);
  // Segments of 2, 0, 4 and 1 rows: the empty one gets no gradient and passes none.
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return segment_max(a, {0, 2, 2, 6, 7}, -3.0); });
}

TEST(SegmentMax, EqualsThePaddedMaskedMaxItReplaces) {
  // The cloud encoder's old path: index rows into a padded [S, L, d] block, mask the padding to
  // -1e30, max over L, zero the empty segments. Same values and the same gradient.
  const Tensor x = random_tensor({9, 4}, 62);
  const std::vector<int64_t> offsets = {0, 3, 3, 8, 9};
  const int64_t S = 4, L = 5, d = 4;
  std::vector<int64_t> index(static_cast<size_t>(S * L), 0);
  Tensor pad = Tensor::full({S, L, 1}, 1.0, DType::kU8), empty = Tensor::zeros({S, 1}, DType::kU8);
  for (int64_t s = 0; s < S; ++s) {
    empty.data<uint8_t>()[s] = offsets[s] == offsets[s + 1];
    for (int64_t r = offsets[s]; r < offsets[s + 1]; ++r) {
      index[static_cast<size_t>(s * L + r - offsets[s])] = r;
      pad.data<uint8_t>()[s * L + r - offsets[s]] = 0;
    }
  }
  Var a(x, true), b(x, true);
  const Var padded = masked_fill(max(masked_fill(reshape(index_select(a, 0, Tensor::from_indices({S * L}, index)), {S, L, d}), pad, -1e30), 1), empty, 0.0);
  const Var direct = segment_max(b, offsets);
  ASSERT_EQ(direct.shape(), (Shape{S, d}));
  EXPECT_EQ(direct.data().to_vector(), padded.data().to_vector());
  const Tensor w = random_tensor({S, d}, 63);
  sum(mul(padded, Var(w))).backward();
  sum(mul(direct, Var(w))).backward();
  EXPECT_EQ(b.grad().to_vector(), a.grad().to_vector());
  EXPECT_THROW(segment_max(b, {0, 5, 3}), Error);
  EXPECT_THROW(segment_max(b, {0, 10}), Error);
}

TEST(OpsGradcheck, SoftmaxAndLogSoftmaxOnEveryAxis) {
  Var a = leaf({2, 3, 4}, 7, -2, 2);
  for (int64_t d = 0; d < 3; ++d) {
    EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return softmax(a, d); });
    EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return log_softmax(a, d); });
  }
}

TEST(OpsGradcheck, MatmulPlainBatchedAndSharedRhs) {
  Var a = leaf({3, 4}, 8), b = leaf({4, 2}, 9);
  EXPECT_GRADCHECK((std::vector<Var>{a, b}), [&] { return matmul(a, b); });
  Var ba = leaf({2, 3, 3, 4}, 10), bb = leaf({2, 3, 4, 2}, 11);
  EXPECT_GRADCHECK((std::vector<Var>{ba, bb}), [&] { return matmul(ba, bb); });
  EXPECT_GRADCHECK((std::vector<Var>{ba, b}), [&] { return matmul(ba, b); });
}

TEST(OpsGradcheck, LinearWithAndWithoutBias) {
  Var x = leaf({2, 3, 5}, 12), w = leaf({4, 5}, 13), b = leaf({4}, 14);
  EXPECT_GRADCHECK((std::vector<Var>{x, w, b}), [&] { return linear(x, w, b); });
  EXPECT_GRADCHECK((std::vector<Var>{x, w}), [&] { return linear(x, w, Var()); });
}

TEST(OpsGradcheck, LayerNormAndGroupNorm) {
  Var x = leaf({3, 6}, 15), w = leaf({6}, 16), b = leaf({6}, 17);
  EXPECT_GRADCHECK((std::vector<Var>{x, w, b}), [&] { return layer_norm(x, w, b); });
  EXPECT_GRADCHECK((std::vector<Var>{x}), [&] { return layer_norm(x, Var(), Var()); });
  Var g = leaf({2, 4, 3}, 18), gw = leaf({4}, 19), gb = leaf({4}, 20);
  EXPECT_GRADCHECK((std::vector<Var>{g, gw, gb}), [&] { return group_norm(g, 2, gw, gb); });
  // 15 positions per channel: the eight-lane sums and their tail; no affine; and an input that
  // needs no gradient while the weight and bias do.
  Var g4 = leaf({2, 4, 3, 5}, 23);
  EXPECT_GRADCHECK((std::vector<Var>{g4, gw, gb}), [&] { return group_norm(g4, 2, gw, gb); });
  EXPECT_GRADCHECK((std::vector<Var>{g4}), [&] { return group_norm(g4, 4, Var(), Var()); });
  const Var fixed(random_tensor({3, 4, 17}, 24), false);
  EXPECT_GRADCHECK((std::vector<Var>{gw, gb}), [&] { return group_norm(fixed, 1, gw, gb); });
}

TEST(OpsGradcheck, ShapeOps) {
  Var a = leaf({2, 3, 4}, 21), b = leaf({2, 2, 4}, 22);
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return reshape(a, {4, -1}); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return permute(a, {2, 0, 1}); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return transpose(a, 0, 2); });
  EXPECT_GRADCHECK((std::vector<Var>{a, b}), [&] { return concat({a, b, a}, 1); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return stack({a, a * 2.0}, 1); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return slice(a, 2, 1, 4, 2); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return slice(a, 1, -2, 3); });
  Var s = leaf({3, 1}, 23);
  EXPECT_GRADCHECK((std::vector<Var>{s}), [&] { return expand(s, {2, 3, 4}); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return flatten(a, 1); });
}

TEST(OpsGradcheck, IndexingOps) {
  Var a = leaf({3, 4}, 24);
  Tensor idx = Tensor::from_indices({2, 4}, {0, 2, 1, 2, 2, 0, 0, 1});
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return gather(a, 0, idx); });
  Tensor idx1 = Tensor::from_indices({3, 2}, {3, 0, 1, 1, 2, 3});
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return gather(a, 1, idx1); });
  Tensor sel = Tensor::from_indices({4}, {2, 0, 2, 1});
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return index_select(a, 0, sel); });
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return index_select(a, 1, sel); });
  Tensor mask = u8_mask({1, 4}, {1, 0, 0, 1});
  EXPECT_GRADCHECK((std::vector<Var>{a}), [&] { return masked_fill(a, mask, -3.0); });
}

TEST(OpsGradcheck, Conv2dWithStrideAndPadding) {
  Var x = leaf({2, 2, 5, 4}, 25), w = leaf({3, 2, 3, 3}, 26), b = leaf({3}, 27);
  EXPECT_GRADCHECK((std::vector<Var>{x, w, b}), [&] { return conv2d(x, w, b, 1, 1); });
  EXPECT_GRADCHECK((std::vector<Var>{x, w}), [&] { return conv2d(x, w, Var(), 2, 0); });
}

TEST(OpsGradcheck, Conv1dWithStrideAndPadding) {
  Var x = leaf({2, 3, 7}, 28), w = leaf({2, 3, 3}, 29), b = leaf({2}, 30);
  EXPECT_GRADCHECK((std::vector<Var>{x, w, b}), [&] { return conv1d(x, w, b, 2, 1); });
}

TEST(OpsGradcheck, Pooling) {
  Var x = leaf({1, 2, 4, 5}, 31);
  EXPECT_GRADCHECK((std::vector<Var>{x}), [&] { return max_pool2d(x, 2, 2); });
  EXPECT_GRADCHECK((std::vector<Var>{x}), [&] { return avg_pool2d(x, 3, 2, 1); });
  EXPECT_GRADCHECK((std::vector<Var>{x}), [&] { return global_avg_pool(x); });
  Var y = leaf({2, 2, 6}, 32);
  EXPECT_GRADCHECK((std::vector<Var>{y}), [&] { return max_pool1d(y, 3, 2, 1); });
}

TEST(OpsGradcheck, EmbeddingAndDropout) {
  Var w = leaf({5, 3}, 33);
  Tensor idx = Tensor::from_indices({2, 3}, {4, 0, 4, 1, 2, 2});
  EXPECT_GRADCHECK((std::vector<Var>{w}), [&] { return embedding(w, idx); });
  Var x = leaf({4, 8}, 34);
  EXPECT_GRADCHECK((std::vector<Var>{x}), [&] { return dropout(x, 0.3, 1234); });
}

TEST(OpsGradcheck, AttentionWithPaddingAndCausalMasks) {
  Var q = leaf({2, 2, 3, 4}, 35), k = leaf({2, 2, 5, 4}, 36), v = leaf({2, 2, 5, 4}, 37);
  Tensor pad = u8_mask({2, 5}, {0, 0, 0, 1, 1, 0, 1, 0, 0, 0});
  EXPECT_GRADCHECK((std::vector<Var>{q, k, v}),
                   [&] { return scaled_dot_product_attention(q, k, v); });
  EXPECT_GRADCHECK((std::vector<Var>{q, k, v}),
                   [&] { return scaled_dot_product_attention(q, k, v, pad); });
  Var ks = leaf({2, 2, 3, 4}, 38), vs = leaf({2, 2, 3, 4}, 39);
  EXPECT_GRADCHECK((std::vector<Var>{q, ks, vs}),
                   [&] { return scaled_dot_product_attention(q, ks, vs, Tensor(), true, 0.7); });
}

TEST(OpsGradcheck, MultiHeadAttentionOnPackedAndSeparateProjections) {
  // Packed QKV [B, L, 3*H*D] (self-attention) and separate q with packed kv (cross-attention).
  Var qkv = leaf({2, 3, 12}, 44), q = leaf({2, 4, 5}, 45), kv = leaf({2, 3, 8}, 46);
  Tensor pad = u8_mask({2, 3}, {0, 0, 1, 0, 1, 0});
  EXPECT_GRADCHECK((std::vector<Var>{qkv}),
                   [&] { return multi_head_attention(qkv, 0, qkv, 4, qkv, 8, 2, 2, pad, true); });
  EXPECT_GRADCHECK((std::vector<Var>{q, kv}),
                   [&] { return multi_head_attention(q, 1, kv, 0, kv, 4, 2, 2, pad); });
  // Same values as the [B, H, L, D] op on explicitly split heads.
  auto heads = [](const Var& x, int64_t col) {
    return permute(reshape(slice(x, 2, col, col + 4), {2, x.size(1), 2, 2}), {0, 2, 1, 3});
  };
  Var ref = scaled_dot_product_attention(heads(qkv, 0), heads(qkv, 4), heads(qkv, 8), pad, true);
  ref = reshape(permute(ref, {0, 2, 1, 3}), {2, 3, 4});
  const auto got = multi_head_attention(qkv, 0, qkv, 4, qkv, 8, 2, 2, pad, true).data().to_vector();
  const auto want = ref.data().to_vector();
  for (size_t i = 0; i < got.size(); ++i) EXPECT_NEAR(got[i], want[i], 1e-12);
}

TEST(OpsGradcheck, AttentionProbabilityDropout) {
  // A fixed seed makes the mask a constant of the function, so differences see it too.
  Var q = leaf({2, 2, 3, 4}, 47), k = leaf({2, 2, 5, 4}, 48), v = leaf({2, 2, 5, 4}, 49);
  Tensor pad = u8_mask({2, 5}, {0, 0, 0, 1, 1, 0, 1, 0, 0, 0});
  EXPECT_GRADCHECK((std::vector<Var>{q, k, v}), [&] {
    return scaled_dot_product_attention(q, k, v, pad, false, 0.0, 0.4, 77);
  });
  Var qkv = leaf({2, 4, 12}, 50), qx = leaf({2, 4, 5}, 51), kv = leaf({2, 3, 8}, 52);
  Tensor pad3 = u8_mask({2, 3}, {0, 0, 1, 0, 1, 0});
  EXPECT_GRADCHECK((std::vector<Var>{qkv}), [&] {
    return multi_head_attention(qkv, 0, qkv, 4, qkv, 8, 2, 2, Tensor(), true, 0.0, 0.3, 5);
  });
  EXPECT_GRADCHECK((std::vector<Var>{qx, kv}), [&] {
    return multi_head_attention(qx, 1, kv, 0, kv, 4, 2, 2, pad3, false, 0.9, 0.5, 6);
  });
}

TEST(OpsGradcheck, AttentionPoolWithPadding) {
  Var x = leaf({3, 4, 5}, 42), u = leaf({2, 5}, 43);
  Tensor pad = u8_mask({3, 4}, {0, 0, 0, 0, 0, 1, 0, 1, 1, 1, 1, 1});  // track 2 fully hidden
  EXPECT_GRADCHECK((std::vector<Var>{x, u}), [&] { return attention_pool(x, u, Tensor(), 0.6); });
  EXPECT_GRADCHECK((std::vector<Var>{x, u}), [&] { return attention_pool(x, u, pad, 0.6); });
}

TEST(OpsGradcheck, Losses) {
  Var p = leaf({3, 4}, 40, -2, 2), t = leaf({3, 4}, 41, -2, 2);
  EXPECT_GRADCHECK((std::vector<Var>{p, t}), [&] { return mse_loss(p, t); });
  EXPECT_GRADCHECK((std::vector<Var>{p, t}), [&] { return l1_loss(p, t); });
  EXPECT_GRADCHECK((std::vector<Var>{p, t}), [&] { return smooth_l1_loss(p, t, 0.8); });
  Tensor cls = Tensor::from_indices({3}, {2, -100, 0});
  EXPECT_GRADCHECK((std::vector<Var>{p}), [&] { return cross_entropy(p, cls); });
}

}  // namespace
}  // namespace histpol::ag
