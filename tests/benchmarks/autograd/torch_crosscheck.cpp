// Writes the inputs, weights, outputs and gradients of small histpol modules to safetensors, for
// scripts/crosscheck_autograd_torch.py to replay in PyTorch (docs/autograd_torch_crosscheck.md).
// Not a test: PyTorch is never a dependency of the product or of its tests.
// Usage: autograd_torch_crosscheck OUT_DIR [f64|f32]
// Per case NAME: NAME.weights.safetensors (the module's state_dict, torch names) and
// NAME.io.safetensors: "in.X" (inputs), "aux.X" (masks, indices), "seed" (the output
// gradient R), "out", "grad.in.X" and "grad.param.P" (gradients of sum(out * R)).
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "formats/safetensors/safetensors.hpp"
#include "libcore/autograd/ops.hpp"
#include "libcore/nn/attention_pool.hpp"
#include "libcore/nn/conv.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/nn/state_dict.hpp"
#include "libcore/nn/transformer.hpp"

namespace histpol::crosscheck {
namespace {

namespace fs = std::filesystem;
namespace st = safetensors;
using ag::DType;
using ag::Tensor;
using ag::Var;

DType g_dtype = DType::kF64;

Tensor uniform(ag::Shape shape, uint32_t seed, double lo = -1, double hi = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> dist(lo, hi);
  std::vector<double> v(static_cast<size_t>(ag::shape_numel(shape)));
  for (double& x : v) x = dist(rng);
  return Tensor::from_values(std::move(shape), v, g_dtype);
}

Var input(ag::Shape shape, uint32_t seed) { return Var(uniform(std::move(shape), seed), true); }

Tensor causal_padding(ag::Shape shape, const std::vector<double>& v) {
  return Tensor::from_values(std::move(shape), v, DType::kU8);
}

st::Dtype st_dtype(DType d) {
  switch (d) {
    case DType::kF32: return st::Dtype::kF32;
    case DType::kF64: return st::Dtype::kF64;
    case DType::kI64: return st::Dtype::kI64;
    case DType::kU8: return st::Dtype::kU8;
  }
  return st::Dtype::kF32;
}

// Every parameter moved off its initial value (LayerNorm's ones and zeros, MHA's zero biases),
// so no gradient formula is checked only at a special point.
void perturb(nn::Module& m, uint32_t seed) {
  uint32_t s = seed;
  for (auto& [name, p] : m.named_parameters()) {
    p->data().add_(uniform(p->shape(), ++s, -0.2, 0.2));
  }
}

struct Named {
  std::string name;
  Var var;
};

// Seeds backward with a fixed random R and writes everything the Python side compares.
void save(const fs::path& dir, const std::string& name, nn::Module* module,
          const std::vector<Named>& inputs, const std::vector<std::pair<std::string, Tensor>>& aux,
          const Var& out) {
  if (module) {
    for (Var* p : module->parameters()) p->zero_grad();
  }
  const Tensor r = uniform(out.shape(), 999);
  ag::sum(out * Var(r)).backward();
  std::vector<Tensor> keep;  // owns every tensor whose bytes are written
  std::vector<st::TensorToWrite> w;
  auto add = [&](const std::string& key, const Tensor& t) {
    keep.push_back(t.clone());
    const Tensor& k = keep.back();
    w.push_back({key, st_dtype(k.dtype()), std::vector<int64_t>(k.shape().begin(), k.shape().end()),
                 std::span<const uint8_t>(static_cast<const uint8_t*>(k.raw()), k.nbytes())});
  };
  keep.reserve(64);
  for (const auto& [k, v] : inputs) {
    add("in." + k, v.data());
    if (v.requires_grad()) add("grad.in." + k, v.grad());
  }
  for (const auto& [k, t] : aux) add("aux." + k, t);
  add("seed", r);
  add("out", out.data());
  if (module) {
    for (auto& [pname, p] : module->named_parameters()) add("grad.param." + pname, p->grad());
    nn::save_safetensors(*module, dir / (name + ".weights.safetensors"), {}, st_dtype(g_dtype));
  }
  st::write(dir / (name + ".io.safetensors"), w);
  std::printf("wrote %s\n", name.c_str());
}

template <class M, class... Args>
std::unique_ptr<M> make(uint32_t seed, Args&&... args) {
  nn::manual_seed(seed);
  auto m = std::make_unique<M>(std::forward<Args>(args)...);
  perturb(*m, seed * 100);
  m->eval();
  return m;
}

void run_all(const fs::path& dir) {
  nn::DefaultDTypeGuard guard(g_dtype);
  const Tensor pad6 = causal_padding({2, 6}, {0, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1});
  const Tensor pad5 = causal_padding({2, 5}, {0, 0, 0, 0, 1, 0, 1, 0, 0, 1});
  {
    auto m = make<nn::Linear>(1, 5, 3);
    Var x = input({4, 5}, 1);
    save(dir, "linear", m.get(), {{"x", x}}, {}, m->forward(x));
  }
  {
    auto m = make<nn::MLP>(2, std::vector<int64_t>{5, 7, 7, 2}, nn::Activation::kGelu);
    Var x = input({3, 5}, 2);
    save(dir, "mlp_gelu", m.get(), {{"x", x}}, {}, m->forward(x));
  }
  {
    auto m = make<nn::LayerNorm>(3, 6);
    Var x = input({3, 4, 6}, 3);
    save(dir, "layer_norm", m.get(), {{"x", x}}, {}, m->forward(x));
  }
  {
    auto m = make<nn::GroupNorm>(4, 2, 6);
    Var x = input({2, 6, 5}, 4);
    save(dir, "group_norm", m.get(), {{"x", x}}, {}, m->forward(x));
  }
  {
    auto m = make<nn::MultiheadAttention>(5, 8, 2);
    Var x = input({2, 5, 8}, 5);
    save(dir, "mha_self_causal", m.get(), {{"x", x}}, {}, m->forward(x, x, x, Tensor(), true));
  }
  {
    auto m = make<nn::MultiheadAttention>(6, 8, 2);
    Var q = input({2, 3, 8}, 6), mem = input({2, 6, 8}, 7);
    save(dir, "mha_cross_padded", m.get(), {{"q", q}, {"mem", mem}}, {{"pad", pad6}},
         m->forward(q, mem, mem, pad6));
  }
  {
    auto m = make<nn::MultiheadAttention>(7, 8, 4);
    Var q = input({2, 3, 8}, 8), k = input({2, 6, 8}, 9), v = input({2, 6, 8}, 10);
    save(dir, "mha_separate_kv", m.get(), {{"q", q}, {"k", k}, {"v", v}}, {},
         m->forward(q, k, v));
  }
  {
    nn::TransformerLayerOptions o{8, 2, 16, 0.0};
    auto m = make<nn::TransformerEncoder>(8, o, 2);
    Var x = input({2, 5, 8}, 11);
    save(dir, "encoder_post_relu_padded", m.get(), {{"x", x}}, {{"pad", pad5}},
         m->forward(x, pad5));
  }
  {
    nn::TransformerLayerOptions o{8, 2, 16, 0.0, nn::Activation::kGelu, true};
    auto m = make<nn::TransformerEncoder>(9, o, 2, true);
    Var x = input({2, 5, 8}, 12);
    save(dir, "encoder_pre_gelu_causal_norm", m.get(), {{"x", x}}, {},
         m->forward(x, Tensor(), true));
  }
  {
    nn::TransformerLayerOptions o{8, 2, 16, 0.0};
    auto m = make<nn::TransformerDecoderLayer>(10, o);
    Var tgt = input({2, 4, 8}, 13), mem = input({2, 6, 8}, 14);
    save(dir, "decoder_layer_post", m.get(), {{"tgt", tgt}, {"mem", mem}}, {{"mem_pad", pad6}},
         m->forward(tgt, mem, true, Tensor(), pad6));
  }
  {
    nn::TransformerLayerOptions o{8, 2, 16, 0.0, nn::Activation::kRelu, true};
    auto m = make<nn::TransformerDecoder>(11, o, 2, true);
    Var tgt = input({2, 4, 8}, 15), mem = input({2, 6, 8}, 16);
    save(dir, "decoder_pre_norm", m.get(), {{"tgt", tgt}, {"mem", mem}}, {},
         m->forward(tgt, mem, true));
  }
  {
    auto m = make<nn::Conv2d>(12, 3, 4, 3, 2, 1);
    Var x = input({2, 3, 9, 9}, 17);
    save(dir, "conv2d_s2_p1", m.get(), {{"x", x}}, {}, m->forward(x));
  }
  {
    auto m = make<nn::Conv1d>(13, 3, 5, 3, 2, 1);
    Var x = input({2, 3, 11}, 18);
    save(dir, "conv1d_s2_p1", m.get(), {{"x", x}}, {}, m->forward(x));
  }
  {
    auto m = make<nn::ResNetBlock>(14, 4, 8, 2, 2);
    Var x = input({2, 4, 8, 8}, 19);
    save(dir, "resnet_block_downsample", m.get(), {{"x", x}}, {}, m->forward(x));
  }
  {
    auto m = make<nn::AttentionPool>(15, 8, 2);
    Var x = input({3, 6, 8}, 20);
    const Tensor pad = causal_padding({3, 6}, {0, 0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 0});
    save(dir, "attention_pool_padded", m.get(), {{"x", x}}, {{"pad", pad}}, m->forward(x, pad));
  }
  {
    auto m = make<nn::FiLM>(16, 4, 3);
    Var x = input({2, 3, 5}, 21), c = input({2, 4}, 22);
    save(dir, "film", m.get(), {{"x", x}, {"cond", c}}, {}, m->forward(x, c));
  }
  {
    auto m = make<nn::Embedding>(17, 6, 4);
    const Tensor idx = Tensor::from_indices({2, 3}, {5, 0, 2, 2, 4, 1});
    save(dir, "embedding", m.get(), {}, {{"idx", idx}}, m->forward(idx));
  }
  // Benchmark-sized layers: full register tiles, several k blocks, the parallel GEMM paths.
  {
    nn::TransformerLayerOptions o{256, 8, 1024, 0.0};
    auto m = make<nn::TransformerEncoder>(18, o, 1);
    Var x = input({8, 64, 256}, 28);
    save(dir, "encoder_d256_bench_layer", m.get(), {{"x", x}}, {}, m->forward(x));
  }
  {
    auto m = make<nn::Conv2d>(19, 32, 64, 3, 2, 1);
    Var x = input({4, 32, 24, 24}, 29);
    save(dir, "conv2d_32_64_bench_layer", m.get(), {{"x", x}}, {}, m->forward(x));
  }
  {
    Var x = input({3, 5}, 23);
    Var out = ag::stack({ag::gelu(x), ag::gelu(x, true), ag::silu(x), ag::mish(x), ag::sigmoid(x),
                         ag::tanh(x), ag::relu(x), ag::softmax(x, -1), ag::log_softmax(x, 0)},
                        0);
    save(dir, "activations", nullptr, {{"x", x}}, {}, out);
  }
  {
    Var pred = input({3, 4}, 24), logits = input({5, 4}, 25);
    Var target(uniform({3, 4}, 26));
    const Tensor labels = Tensor::from_indices({5}, {1, -100, 3, 0, 2});
    Var out = ag::stack({ag::mse_loss(pred, target), ag::l1_loss(pred, target),
                         ag::smooth_l1_loss(pred, target, 0.5),
                         ag::cross_entropy(logits, labels)},
                        0);
    save(dir, "losses", nullptr, {{"pred", pred}, {"target", target}, {"logits", logits}},
         {{"labels", labels}}, out);
  }
  {
    Var x = input({2, 3, 7, 7}, 27);
    Var out = ag::concat({ag::flatten(ag::max_pool2d(x, 3, 2, 1), 1),
                          ag::flatten(ag::avg_pool2d(x, 2, 2, 0), 1)},
                         1);
    save(dir, "pooling", nullptr, {{"x", x}}, {}, out);
  }
}

}  // namespace
}  // namespace histpol::crosscheck

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR [f64|f32]\n", argv[0]);
    return 2;
  }
  using histpol::crosscheck::g_dtype;
  if (argc > 2) g_dtype = std::string(argv[2]) == "f32" ? histpol::ag::DType::kF32
                                                        : histpol::ag::DType::kF64;
  std::filesystem::create_directories(argv[1]);
  try {
    histpol::crosscheck::run_all(argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
