// ConditionalUnet1D: the diffusion head's denoiser over the action horizon.
#include "libcore/policy/diffusion_unet.hpp"

#include "libcore/base/error.hpp"
#include "libcore/nn/positional.hpp"

namespace histpol::policy {

Conv1dBlock::Conv1dBlock(int64_t in, int64_t out, int64_t kernel, int64_t groups)
    : conv(in, out, kernel, 1, kernel / 2), norm(groups, out) {
  register_module("block.0", conv);
  register_module("block.1", norm);
}

Var Conv1dBlock::forward(const Var& x) const { return ag::mish(norm.forward(conv.forward(x))); }

ConditionalResidualBlock1D::ConditionalResidualBlock1D(int64_t in, int64_t out, int64_t cond_dim, int64_t kernel, int64_t groups)
    : block0(in, out, kernel, groups), block1(out, out, kernel, groups), film(cond_dim, out) {
  register_module("blocks.0", block0);
  register_module("blocks.1", block1);
  register_module("cond_encoder", film);
  if (in != out) {
    residual_conv = std::make_unique<nn::Conv1d>(in, out, 1);
    register_module("residual_conv", *residual_conv);
  }
}

Var ConditionalResidualBlock1D::forward(const Var& x, const Var& cond) const {
  Var out = block1.forward(film.forward(block0.forward(x), cond));
  return out + (residual_conv ? residual_conv->forward(x) : x);
}

ConditionalUnet1D::Level::Level(int64_t in, int64_t out, int64_t cond_dim, const UnetOptions& o, int stride)
    : res0(in, out, cond_dim, o.kernel, o.groups), res1(out, out, cond_dim, o.kernel, o.groups) {
  register_module("0", res0);
  register_module("1", res1);
  if (stride == 2) {
    resample = std::make_unique<nn::Conv1d>(out, out, 3, 2, 1);
    register_module("2.conv", *resample);
  } else if (stride == 1) {  // x2 upsampling: both output phases from one Conv1d (2 x out channels)
    resample = std::make_unique<nn::Conv1d>(out, 2 * out, 3, 1, 1);
    register_module("2.conv", *resample);
  }
}

ConditionalUnet1D::ConditionalUnet1D(const UnetOptions& o)
    : step_mlp({o.step_embed_dim, 4 * o.step_embed_dim, o.step_embed_dim}, nn::Activation::kMish),
      final_block(o.down_dims.at(0), o.down_dims.at(0), o.kernel, o.groups),
      final_conv(o.down_dims.at(0), o.input_dim, 1),
      options_(o) {
  for (int64_t d : o.down_dims)
    if (d % o.groups != 0) throw Error("diffusion U-Net: widths must be multiples of " + std::to_string(o.groups) + " (GroupNorm groups)");
  if (o.step_embed_dim % 2 != 0) throw Error("diffusion U-Net: the step embedding width must be even");
  register_module("diffusion_step_encoder", step_mlp);
  const int64_t cond_dim = o.step_embed_dim + o.global_cond_dim;
  const size_t levels = o.down_dims.size();
  for (size_t i = 0; i < levels; ++i) {
    const int64_t in = i == 0 ? o.input_dim : o.down_dims[i - 1];
    down.push_back(std::make_unique<Level>(in, o.down_dims[i], cond_dim, o, i + 1 < levels ? 2 : 0));
    register_module("down_modules." + std::to_string(i), *down.back());
  }
  for (int i = 0; i < 2; ++i) {
    mid.push_back(std::make_unique<ConditionalResidualBlock1D>(o.down_dims.back(), o.down_dims.back(), cond_dim, o.kernel, o.groups));
    register_module("mid_modules." + std::to_string(i), *mid.back());
  }
  // Up levels mirror down levels 1.. in reverse; each takes [x, skip] and upsamples by 2.
  for (size_t i = levels - 1; i >= 1; --i) {
    up.push_back(std::make_unique<Level>(2 * o.down_dims[i], o.down_dims[i - 1], cond_dim, o, 1));
    register_module("up_modules." + std::to_string(up.size() - 1), *up.back());
  }
  register_module("final_conv.0", final_block);
  register_module("final_conv.1", final_conv);
}

namespace {

// Sub-pixel x2 upsampling: conv [B, 2C, l] holds output phase p of channel c in channel
// p * C + c; interleaving gives [B, C, 2 l], trimmed to `length` (odd lengths).
Var interleave_phases(const Var& y, int64_t length) {
  const int64_t B = y.size(0), C = y.size(1) / 2, l = y.size(2);
  Var x = ag::reshape(ag::permute(ag::reshape(y, {B, 2, C, l}), {0, 2, 3, 1}), {B, C, 2 * l});
  return length == 2 * l ? x : ag::slice(x, 2, 0, length);
}

}  // namespace

Var ConditionalUnet1D::forward(const Var& sample, const std::vector<int>& timesteps, const Var& global_cond) const {
  const int64_t B = sample.size(0);
  if (sample.ndim() != 3 || sample.size(1) != options_.input_dim || static_cast<int64_t>(timesteps.size()) != B ||
      global_cond.ndim() != 2 || global_cond.size(0) != B || global_cond.size(1) != options_.global_cond_dim)
    throw Error("diffusion U-Net: sample " + ag::shape_str(sample.shape()) + " / condition " + ag::shape_str(global_cond.shape()) +
                " do not fit [B, " + std::to_string(options_.input_dim) + ", H] / [B, " + std::to_string(options_.global_cond_dim) + "]");
  std::vector<double> t(timesteps.begin(), timesteps.end());
  const Var step = step_mlp.forward(Var(nn::sinusoidal_encoding(ag::Tensor::from_values({B}, t, sample.dtype()), options_.step_embed_dim)));
  // Every FiLM reads Mish([step, global]) (DP's cond_encoder starts with a Mish).
  const Var cond = ag::mish(ag::concat({step, global_cond}, 1));

  Var x = sample;
  std::vector<Var> skips;
  std::vector<int64_t> lengths;
  for (const auto& level : down) {
    x = level->res1.forward(level->res0.forward(x, cond), cond);
    skips.push_back(x);
    lengths.push_back(x.size(2));
    if (level->resample) x = level->resample->forward(x);
  }
  for (const auto& block : mid) x = block->forward(x, cond);
  for (const auto& level : up) {
    x = ag::concat({x, skips.back()}, 1);
    skips.pop_back();
    lengths.pop_back();
    x = level->res1.forward(level->res0.forward(x, cond), cond);
    x = interleave_phases(level->resample->forward(x), lengths.back());
  }
  return final_conv.forward(final_block.forward(x));
}

}  // namespace histpol::policy
