// End to end: a small transformer learns to reverse token sequences to near-zero loss with
// AdamW, warm-up + cosine schedule and clipping, and the run is bit-identical when repeated.
#include <gtest/gtest.h>

#include <random>

#include "libcore/nn/init.hpp"
#include "libcore/nn/positional.hpp"
#include "libcore/nn/transformer.hpp"
#include "libcore/optim/optim.hpp"

namespace histpol::nn {
namespace {

constexpr int64_t kVocab = 6, kLen = 6, kDim = 32, kBatch = 32;

struct ReverserModel : Module {
  ReverserModel()
      : embed(kVocab, kDim),
        pe(kDim, kLen),
        encoder(TransformerLayerOptions{kDim, 4, 64, 0.0, Activation::kGelu, true}, 2, true),
        head(kDim, kVocab) {
    register_module("embed", embed);
    register_module("encoder", encoder);
    register_module("head", head);
  }
  Var forward(const Tensor& tokens) const {
    return head.forward(encoder.forward(pe.forward(embed.forward(tokens))));
  }
  Embedding embed;
  SinusoidalPositionalEncoding1D pe;
  TransformerEncoder encoder;
  Linear head;
};

std::vector<double> train_reverser(int steps, double* final_loss) {
  manual_seed(7);
  ReverserModel model;
  FlatParameters flat(model);
  optim::AdamW opt(flat, {3e-3, 0.9, 0.98, 1e-8, 0.01});
  std::mt19937 rng(11);
  std::uniform_int_distribution<int64_t> tok(0, kVocab - 1);
  double loss_value = 0;
  for (int step = 0; step < steps; ++step) {
    std::vector<int64_t> in(kBatch * kLen), out(kBatch * kLen);
    for (int64_t b = 0; b < kBatch; ++b) {
      for (int64_t i = 0; i < kLen; ++i) in[b * kLen + i] = tok(rng);
      for (int64_t i = 0; i < kLen; ++i) out[b * kLen + i] = in[b * kLen + kLen - 1 - i];
    }
    Var logits = model.forward(Tensor::from_indices({kBatch, kLen}, in));
    Var loss = ag::cross_entropy(ag::reshape(logits, {kBatch * kLen, kVocab}),
                                 Tensor::from_indices({kBatch * kLen}, out));
    flat.zero_grad();
    loss.backward();
    optim::clip_grad_norm(flat.grads(), 1.0);
    opt.set_lr(optim::cosine_with_warmup(step, 3e-3, 20, steps, 1e-4));
    opt.step();
    loss_value = loss.item();
  }
  *final_loss = loss_value;
  return flat.values().to_vector();
}

TEST(ToyTransformer, LearnsToReverseSequencesToNearZeroLoss) {
  double loss = 0;
  train_reverser(400, &loss);
  EXPECT_LT(loss, 0.02);
}

TEST(ToyTransformer, TrainingIsBitIdenticalRunToRun) {
  double a = 0, b = 0;
  const auto wa = train_reverser(15, &a);
  const auto wb = train_reverser(15, &b);
  EXPECT_EQ(a, b);
  EXPECT_EQ(wa, wb);
}

}  // namespace
}  // namespace histpol::nn
