// Module naming (PyTorch state_dict keys), layouts, modes, flat buffers and encodings.
#include <gtest/gtest.h>

#include <cmath>

#include "libcore/nn/conv.hpp"
#include "libcore/nn/flat_parameters.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/nn/positional.hpp"
#include "libcore/nn/transformer.hpp"

namespace histpol::nn {
namespace {

std::vector<std::pair<std::string, Shape>> names_and_shapes(Module& m) {
  std::vector<std::pair<std::string, Shape>> out;
  for (auto& [name, var] : m.named_parameters()) out.emplace_back(name, var->shape());
  return out;
}

TEST(Module, Conv2dChannelsLastIsTheNchwLayerInAnotherLayout) {
  manual_seed(3);
  Conv2d conv(3, 32, 3, 2, 1);
  const Tensor img = Tensor::from_values(
      {2, 3, 10, 10}, [] {
        std::vector<double> v(600);
        for (size_t i = 0; i < v.size(); ++i) v[i] = std::sin(0.37 * static_cast<double>(i));
        return v;
      }(),
      DType::kF32);
  const Var x(img);
  const Var want = ag::to_channels_last(ag::relu(conv.forward(x)));
  const Var got = conv.forward_channels_last(ag::to_channels_last(x), true);
  ASSERT_EQ(got.shape(), (Shape{2, 5, 5, 32}));
  const auto g = got.data().to_vector(), w = want.data().to_vector();
  for (size_t i = 0; i < g.size(); ++i) ASSERT_NEAR(g[i], w[i], 1e-5) << i;
}

TEST(Module, TransformerEncoderMatchesTorchStateDictKeys) {
  TransformerLayerOptions o{8, 2, 16};
  TransformerEncoder enc(o, 2, true);
  const auto got = names_and_shapes(enc);
  // torch.nn.TransformerEncoder(TransformerEncoderLayer(8, 2, 16), 2, LayerNorm(8)) keys.
  const std::vector<std::pair<std::string, Shape>> layer0 = {
      {"layers.0.self_attn.in_proj_weight", {24, 8}},
      {"layers.0.self_attn.in_proj_bias", {24}},
      {"layers.0.self_attn.out_proj.weight", {8, 8}},
      {"layers.0.self_attn.out_proj.bias", {8}},
      {"layers.0.linear1.weight", {16, 8}},
      {"layers.0.linear1.bias", {16}},
      {"layers.0.linear2.weight", {8, 16}},
      {"layers.0.linear2.bias", {8}},
      {"layers.0.norm1.weight", {8}},
      {"layers.0.norm1.bias", {8}},
      {"layers.0.norm2.weight", {8}},
      {"layers.0.norm2.bias", {8}},
  };
  ASSERT_EQ(got.size(), 2 * layer0.size() + 2);
  for (size_t i = 0; i < layer0.size(); ++i) EXPECT_EQ(got[i], layer0[i]);
  EXPECT_EQ(got[layer0.size()].first, "layers.1.self_attn.in_proj_weight");
  EXPECT_EQ(got.back().first, "norm.bias");
}

TEST(Module, DecoderMlpAndResNetNames) {
  TransformerDecoderLayer dec(TransformerLayerOptions{8, 2, 16});
  const auto d = names_and_shapes(dec);
  EXPECT_EQ(d[4].first, "multihead_attn.in_proj_weight");
  EXPECT_EQ(d.back().first, "norm3.bias");
  MLP mlp({3, 4, 5});
  const auto m = names_and_shapes(mlp);
  ASSERT_EQ(m.size(), 4u);
  EXPECT_EQ(m[0], (std::pair<std::string, Shape>{"0.weight", {4, 3}}));
  EXPECT_EQ(m[2], (std::pair<std::string, Shape>{"2.weight", {5, 4}}));
  ResNetBlock block(4, 8, 2, 4);
  const auto r = names_and_shapes(block);
  EXPECT_EQ(r[0], (std::pair<std::string, Shape>{"conv1.weight", {8, 4, 3, 3}}));
  EXPECT_EQ(r.back().first, "downsample.1.bias");
}

TEST(Module, TrainAndEvalPropagateToChildren) {
  TransformerEncoder enc(TransformerLayerOptions{8, 2, 16}, 1);
  EXPECT_TRUE(enc.layers[0]->self_attn.is_training());
  enc.eval();
  EXPECT_FALSE(enc.layers[0]->self_attn.out_proj.is_training());
  enc.train();
  EXPECT_TRUE(enc.layers[0]->linear1.is_training());
}

TEST(Module, DropoutOnlyInTrainingMode) {
  manual_seed(1);
  TransformerEncoderLayer layer(TransformerLayerOptions{8, 2, 16, 0.5});
  Var x(Tensor::full({2, 4, 8}, 0.5));
  layer.eval();
  const auto a = layer.forward(x).data().to_vector();
  EXPECT_EQ(layer.forward(x).data().to_vector(), a);
  layer.train();
  EXPECT_NE(layer.forward(x).data().to_vector(), a);
}

TEST(Module, AttentionDropoutOnlyInTrainingModeAndOptInForLayers) {
  manual_seed(3);
  MultiheadAttention mha(8, 2, true, 0.5);
  EXPECT_EQ(mha.dropout(), 0.5);
  EXPECT_THROW(mha.set_dropout(1.0), Error);
  Tensor xt = Tensor::zeros({2, 5, 8}, DType::kF32);
  for (int64_t i = 0; i < xt.numel(); ++i) xt.data<float>()[i] = std::sin(0.37f * i);
  Var x(xt);
  mha.eval();
  const auto a = mha.forward(x, x, x).data().to_vector();
  mha.set_dropout(0.0);
  EXPECT_EQ(mha.forward(x, x, x).data().to_vector(), a);
  mha.set_dropout(0.5);
  mha.train();
  const auto b = mha.forward(x, x, x).data().to_vector();
  EXPECT_NE(b, a);
  EXPECT_NE(mha.forward(x, x, x).data().to_vector(), b);  // a fresh mask every forward
  // Layers keep exact attention unless asked: attention_dropout defaults to 0.
  TransformerLayerOptions o{8, 2, 16, 0.1};
  EXPECT_EQ(TransformerEncoderLayer(o).self_attn.dropout(), 0.0);
  o.attention_dropout = 0.1;
  EXPECT_EQ(TransformerDecoderLayer(o).multihead_attn.dropout(), 0.1);
}

TEST(Module, SeededConstructionIsReproducible) {
  manual_seed(42);
  Linear a(5, 7);
  manual_seed(42);
  Linear b(5, 7);
  EXPECT_EQ(a.weight.data().to_vector(), b.weight.data().to_vector());
  for (double w : a.weight.data().to_vector()) EXPECT_LE(std::abs(w), 1 / std::sqrt(5.0));
}

TEST(FlatParameters, ParametersAndGradientsLiveInTwoFlatBuffers) {
  MLP mlp({3, 4, 2});
  const auto before = mlp.layers[1]->weight.data().to_vector();
  FlatParameters flat(mlp);
  EXPECT_EQ(flat.size(), mlp.num_parameters());
  EXPECT_EQ(mlp.layers[1]->weight.data().to_vector(), before);  // values survive the move
  EXPECT_EQ(mlp.layers[0]->weight.data().raw(), flat.values().raw());
  Var x(Tensor::full({5, 3}, 1.0));
  ag::sum(mlp.forward(x)).backward();
  const auto& last_bias = flat.entries().back();
  EXPECT_EQ(last_bias.name, "2.bias");
  EXPECT_DOUBLE_EQ(flat.grads().at(last_bias.offset), 5.0);  // d(sum)/d(bias) = batch size
  EXPECT_EQ(mlp.layers[1]->bias.grad().raw(),
            static_cast<const char*>(flat.grads().raw()) + last_bias.offset * 4);
  flat.zero_grad();
  EXPECT_EQ(mlp.layers[1]->bias.grad().at(0), 0.0);
}

TEST(Positional, SinusoidalValuesAndShapes) {
  Tensor pe = sinusoidal_encoding_1d(5, 4, DType::kF64);
  EXPECT_EQ(pe.shape(), (Shape{5, 4}));
  EXPECT_NEAR(pe.at(3 * 4 + 0), std::sin(3.0), 1e-12);
  EXPECT_NEAR(pe.at(3 * 4 + 3), std::cos(3.0 / 100.0), 1e-12);
  Tensor coords = Tensor::from_values({2, 3}, {0, 0, 0, 1, 2, 3}, DType::kF64);
  Tensor pe3 = sinusoidal_encoding_3d(coords, 12);
  EXPECT_EQ(pe3.shape(), (Shape{2, 12}));
  EXPECT_NEAR(pe3.at(12 + 4 + 0), std::sin(2.0), 1e-12);  // y channels start at dim/3
  EXPECT_NEAR(pe3.at(1), 1.0, 1e-12);                     // cos(0)
  EXPECT_THROW(sinusoidal_encoding_3d(coords, 10), Error);
}

TEST(Positional, PaddedThreeDEncodingFillsTheDivisiblePartAndZerosTheRest) {
  const std::vector<double> xyz{0.5, -1.0, 2.0, 3.0, 0.25, -0.75};
  const Tensor exact = sinusoidal_encoding_3d(Tensor::from_values({2, 3}, xyz, DType::kF64), 12, 2.0);
  const Tensor padded = sinusoidal_encoding_3d_padded(xyz, 16, 2.0, DType::kF32);
  ASSERT_EQ(padded.shape(), (Shape{2, 16}));
  EXPECT_EQ(padded.dtype(), DType::kF32);
  for (int64_t p = 0; p < 2; ++p) {
    for (int64_t j = 0; j < 12; ++j) EXPECT_FLOAT_EQ(padded.at(p * 16 + j), static_cast<float>(exact.at(p * 12 + j)));
    for (int64_t j = 12; j < 16; ++j) EXPECT_EQ(padded.at(p * 16 + j), 0.0) << "channel " << j;
  }
  // A width below 6 carries no encoding at all, and a ragged coordinate list is refused.
  const Tensor narrow = sinusoidal_encoding_3d_padded(xyz, 4, 2.0, DType::kF64);
  for (int64_t i = 0; i < narrow.numel(); ++i) EXPECT_EQ(narrow.at(i), 0.0);
  EXPECT_THROW(sinusoidal_encoding_3d_padded({1.0, 2.0}, 12, 1.0, DType::kF32), Error);
}

}  // namespace
}  // namespace histpol::nn
