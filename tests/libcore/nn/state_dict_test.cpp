// Saving a module to safetensors under PyTorch names and loading it back.
#include "libcore/nn/state_dict.hpp"

#include <gtest/gtest.h>

#include <filesystem>

#include "libcore/nn/init.hpp"
#include "libcore/nn/transformer.hpp"

namespace histpol::nn {
namespace {

std::filesystem::path temp_file(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("histpol_nn_" + name + ".safetensors");
}

TEST(StateDict, RoundTripsATransformerUnderTorchNames) {
  manual_seed(1);
  TransformerEncoder a(TransformerLayerOptions{8, 2, 16}, 2);
  const auto path = temp_file("rt");
  save_safetensors(a, path, {{"format", "pt"}});
  const auto file = safetensors::File::read(path);
  EXPECT_EQ(file.metadata().at("format"), "pt");
  EXPECT_EQ(file.at("layers.1.self_attn.in_proj_weight").shape, (std::vector<int64_t>{24, 8}));
  manual_seed(2);
  TransformerEncoder b(TransformerLayerOptions{8, 2, 16}, 2);
  const LoadSummary s = load_safetensors(b, path);
  EXPECT_EQ(s.loaded, static_cast<int>(a.parameters().size()));
  auto pa = a.parameters(), pb = b.parameters();
  for (size_t i = 0; i < pa.size(); ++i) {
    EXPECT_EQ(pa[i]->data().to_vector(), pb[i]->data().to_vector());
  }
  std::filesystem::remove(path);
}

TEST(StateDict, Bf16ExportRoundsAndStrictLoadingReportsMismatches) {
  manual_seed(3);
  MLP small({4, 8, 2});
  const auto path = temp_file("bf16");
  save_safetensors(small, path, {}, safetensors::Dtype::kBF16);
  MLP copy({4, 8, 2});
  load_safetensors(copy, path);
  const auto w0 = small.layers[0]->weight.data().to_vector();
  const auto w1 = copy.layers[0]->weight.data().to_vector();
  for (size_t i = 0; i < w0.size(); ++i) EXPECT_NEAR(w0[i], w1[i], std::abs(w0[i]) / 128 + 1e-9);

  MLP bigger({4, 8, 2, 2});  // has an extra "4.*" layer
  EXPECT_THROW(load_safetensors(bigger, path), Error);
  const LoadSummary s = load_safetensors(bigger, path, /*strict=*/false);
  EXPECT_EQ(s.missing, (std::vector<std::string>{"4.weight", "4.bias"}));
  MLP other({4, 3, 2});
  EXPECT_THROW(load_safetensors(other, path, false), Error);  // shape mismatch always throws
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace histpol::nn
