// Float64 Jacobian checks for every module, over its input and all of its parameters.
#include <gtest/gtest.h>

#include <random>

#include "libcore/autograd/gradcheck.hpp"
#include "libcore/nn/attention_pool.hpp"
#include "libcore/nn/conv.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/nn/positional.hpp"
#include "libcore/nn/transformer.hpp"

namespace histpol::nn {
namespace {

Var input(Shape shape, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> dist(-1, 1);
  std::vector<double> v(static_cast<size_t>(ag::shape_numel(shape)));
  for (double& x : v) x = dist(rng);
  return Var(Tensor::from_values(std::move(shape), v, DType::kF64), true);
}

// Checks d(output)/d(input) and d(output)/d(every parameter) of `module`.
void expect_module_gradcheck(Module& module, std::vector<Var> inputs,
                             const std::function<Var()>& f) {
  module.eval();  // no dropout: finite differences need a deterministic function
  for (Var* p : module.parameters()) inputs.push_back(*p);
  const auto r = ag::check_jacobian(inputs, f);
  EXPECT_TRUE(r.ok) << r.report << " (max error " << r.max_abs_error << ")";
  EXPECT_GT(r.checked, 0);
}

class ModuleGradcheck : public ::testing::Test {
 protected:
  void SetUp() override { manual_seed(3); }
  DefaultDTypeGuard f64_{DType::kF64};
};

TEST_F(ModuleGradcheck, LinearAndMLP) {
  Linear lin(4, 3);
  Var x = input({2, 4}, 1);
  expect_module_gradcheck(lin, {x}, [&] { return lin.forward(x); });
  MLP mlp({4, 5, 2}, Activation::kGelu);
  expect_module_gradcheck(mlp, {x}, [&] { return mlp.forward(x); });
}

TEST_F(ModuleGradcheck, Norms) {
  LayerNorm ln(5);
  ln.weight.data().copy_from(input({5}, 2).data());  // away from the trivial init
  Var x = input({3, 5}, 3);
  expect_module_gradcheck(ln, {x}, [&] { return ln.forward(x); });
  GroupNorm gn(2, 4);
  Var y = input({2, 4, 3}, 4);
  expect_module_gradcheck(gn, {y}, [&] { return gn.forward(y); });
}

TEST_F(ModuleGradcheck, SelfAndCrossAttentionWithMasks) {
  MultiheadAttention mha(4, 2);
  Var x = input({2, 3, 4}, 5), mem = input({2, 5, 4}, 6);
  Tensor pad = Tensor::from_values({2, 5}, {0, 0, 1, 0, 1, 0, 0, 0, 0, 1}, DType::kU8);
  expect_module_gradcheck(mha, {x}, [&] { return mha.forward(x, x, x, Tensor(), true); });
  expect_module_gradcheck(mha, {x, mem}, [&] { return mha.forward(x, mem, mem, pad); });
  Var val = input({2, 5, 4}, 7);
  expect_module_gradcheck(mha, {x, mem, val}, [&] { return mha.forward(x, mem, val); });
}

TEST_F(ModuleGradcheck, AttentionWithProbabilityDropoutInTrainingMode) {
  // Training mode, with the dropout seed stream reset on every call, so the mask is fixed.
  MultiheadAttention mha(4, 2, true, 0.4);
  Var x = input({2, 3, 4}, 8), mem = input({2, 5, 4}, 9);
  std::vector<Var> leaves{x, mem};
  for (Var* p : mha.parameters()) leaves.push_back(*p);
  mha.train();
  const auto f = [&] {
    ag::manual_seed(11);
    return mha.forward(x, x, x, Tensor(), true) + ag::sum(mha.forward(x, mem, mem), 2, true);
  };
  const auto r = ag::check_jacobian(leaves, f);
  EXPECT_TRUE(r.ok) << r.report << " (max error " << r.max_abs_error << ")";
  const auto trained = f().data().to_vector();
  mha.eval();
  EXPECT_NE(f().data().to_vector(), trained);  // the mask really was applied
}

TEST_F(ModuleGradcheck, AttentionPoolMatchesMultiheadAttentionAndItsGradients) {
  AttentionPool pool(6, 2);
  pool.attn.in_proj_bias.data().copy_from(input({18}, 20).data());  // nonzero biases
  Var x = input({3, 5, 6}, 21);
  Tensor pad = Tensor::from_values({3, 5}, {0, 0, 0, 0, 0, 0, 0, 1, 1, 0, 1, 0, 0, 0, 0},
                                   DType::kU8);
  // The collapsed form must equal plain cross-attention from the expanded query.
  Var q = ag::expand(ag::reshape(pool.query, {1, 1, 6}), {3, 1, 6});
  const auto expected = pool.attn.forward(q, x, x, pad).data().to_vector();
  const auto got = pool.forward(x, pad).data().to_vector();
  ASSERT_EQ(got.size(), expected.size());
  for (size_t i = 0; i < got.size(); ++i) EXPECT_NEAR(got[i], expected[i], 1e-12);
  expect_module_gradcheck(pool, {x}, [&] { return pool.forward(x, pad); });
}

TEST_F(ModuleGradcheck, TransformerLayersPreAndPostNorm) {
  for (bool norm_first : {false, true}) {
    TransformerLayerOptions o{4, 2, 6, 0.1, Activation::kGelu, norm_first};
    TransformerEncoderLayer enc(o);
    Var x = input({1, 3, 4}, 8), mem = input({1, 2, 4}, 9);
    Tensor pad = Tensor::from_values({1, 3}, {0, 0, 1}, DType::kU8);
    expect_module_gradcheck(enc, {x}, [&] { return enc.forward(x, pad); });
    TransformerDecoderLayer dec(o);
    expect_module_gradcheck(dec, {x, mem}, [&] { return dec.forward(x, mem, true); });
  }
}

TEST_F(ModuleGradcheck, TransformerStacks) {
  TransformerLayerOptions o{4, 1, 4, 0.0, Activation::kRelu, true};
  TransformerEncoder enc(o, 2, true);
  Var x = input({1, 2, 4}, 10);
  expect_module_gradcheck(enc, {x}, [&] { return enc.forward(x); });
  TransformerDecoder dec(o, 1, true);
  Var mem = input({1, 3, 4}, 17);
  expect_module_gradcheck(dec, {x, mem}, [&] { return dec.forward(x, mem, true); });
}

TEST_F(ModuleGradcheck, ConvolutionsAndResNetBlock) {
  Conv1d c1(2, 3, 3, 2, 1);
  Var x1 = input({2, 2, 6}, 11);
  expect_module_gradcheck(c1, {x1}, [&] { return c1.forward(x1); });
  Conv2d c2(2, 2, 3, 1, 1);
  Var x2 = input({1, 2, 4, 4}, 12);
  expect_module_gradcheck(c2, {x2}, [&] { return c2.forward(x2); });
  Var x2_nhwc = input({1, 4, 4, 2}, 18);
  expect_module_gradcheck(c2, {x2_nhwc}, [&] { return c2.forward_channels_last(x2_nhwc, true); });
  ResNetBlock block(2, 4, 2, 2);  // with a downsampling skip
  Var x3 = input({1, 2, 4, 4}, 13);
  expect_module_gradcheck(block, {x3}, [&] { return block.forward(x3); });
}

TEST_F(ModuleGradcheck, EmbeddingFiLMAndPositionalEncoding) {
  Embedding emb(6, 3);
  Tensor idx = Tensor::from_indices({2, 2}, {5, 0, 5, 2});
  expect_module_gradcheck(emb, {}, [&] { return emb.forward(idx); });
  FiLM film(3, 2);
  Var feat = input({2, 2, 3}, 14), cond = input({2, 3}, 15);
  expect_module_gradcheck(film, {feat, cond}, [&] { return film.forward(feat, cond); });
  SinusoidalPositionalEncoding1D pe(4, 10);
  Var seq = input({2, 3, 4}, 16);
  const auto r = ag::check_jacobian({seq}, [&] { return pe.forward(seq); });
  EXPECT_TRUE(r.ok) << r.report;
}

}  // namespace
}  // namespace histpol::nn
