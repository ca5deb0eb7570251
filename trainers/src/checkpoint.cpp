// Checkpoint files: model.*, optim.*, ema.shadow and log.* tensors plus counters in metadata.
#include "trainers/src/checkpoint.hpp"

#include <cstring>
#include <nlohmann/json.hpp>

#include "formats/safetensors/safetensors.hpp"
#include "libcore/base/error.hpp"
#include "libcore/nn/state_dict.hpp"
#include "libcore/policy/policy.hpp"

namespace histpol::trainers {
namespace fs = std::filesystem;
using safetensors::Dtype;

namespace {

std::span<const uint8_t> bytes_of(const ag::Tensor& t) {
  return {static_cast<const uint8_t*>(t.raw()), t.nbytes()};
}

void restore(const safetensors::File& file, const std::string& name, ag::Tensor& into, const fs::path& path) {
  const auto& view = file.at(name);
  if (view.dtype != Dtype::kF32 || static_cast<size_t>(view.numel()) != static_cast<size_t>(into.numel()))
    throw Error("checkpoint tensor '" + name + "' does not fit this model (" + std::to_string(view.numel()) + " values, model has " +
                    std::to_string(into.numel()) + ")",
                ErrorContext{path.string(), {}, name, "resume with the config the run was started with, or start a new --out"});
  std::memcpy(into.raw(), view.data, view.nbytes);
}

// The "model.<name>" tensors into the flat parameter buffer.
void restore_parameters(const safetensors::File& file, nn::FlatParameters& params, const fs::path& path) {
  ag::Tensor& values = params.values();
  for (const auto& e : params.entries()) {
    ag::Tensor view = values.flat_view(e.offset, e.shape);
    restore(file, "model." + e.name, view, path);
  }
}

}  // namespace

void write_checkpoint(const fs::path& path, nn::FlatParameters& params, const ag::Tensor& exp_avg, const ag::Tensor& exp_avg_sq,
                      const ag::Tensor* ema_shadow, const CheckpointState& s) {
  std::vector<safetensors::TensorToWrite> tensors;
  const ag::Tensor& values = params.values();
  for (const auto& e : params.entries()) {
    const ag::Tensor view = values.flat_view(e.offset, e.shape);
    tensors.push_back({"model." + e.name, Dtype::kF32, std::vector<int64_t>(e.shape.begin(), e.shape.end()), bytes_of(view)});
  }
  tensors.push_back({"optim.exp_avg", Dtype::kF32, {exp_avg.numel()}, bytes_of(exp_avg)});
  tensors.push_back({"optim.exp_avg_sq", Dtype::kF32, {exp_avg_sq.numel()}, bytes_of(exp_avg_sq)});
  if (ema_shadow) tensors.push_back({"ema.shadow", Dtype::kF32, {ema_shadow->numel()}, bytes_of(*ema_shadow)});
  std::vector<float> val_flat;
  for (const auto& [step, loss] : s.log.val) val_flat.insert(val_flat.end(), {static_cast<float>(step), loss});
  const auto span = [](const std::vector<float>& v) {
    return std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(v.data()), v.size() * sizeof(float));
  };
  tensors.push_back({"log.train_loss", Dtype::kF32, {static_cast<int64_t>(s.log.train.size())}, span(s.log.train)});
  tensors.push_back({"log.val_loss", Dtype::kF32, {static_cast<int64_t>(s.log.val.size()), 2}, span(val_flat)});
  safetensors::write(path, tensors,
                     {{"format", "histpol-checkpoint"},
                      {"step", std::to_string(s.step)},
                      {"adam_steps", std::to_string(s.adam_steps)},
                      {"ema_updates", std::to_string(s.ema_updates)},
                      {"config", s.config}});
}

CheckpointState read_checkpoint(const fs::path& path, const std::string& expected_config, nn::FlatParameters& params,
                                ag::Tensor& exp_avg, ag::Tensor& exp_avg_sq, ag::Tensor* ema_shadow) {
  const safetensors::File file = safetensors::File::read(path);
  const auto& meta = file.metadata();
  auto field = [&](const std::string& key) {
    const auto it = meta.find(key);
    if (it == meta.end())
      throw Error("checkpoint metadata lacks '" + key + "'", ErrorContext{path.string(), {}, key, "not a histpol checkpoint?"});
    return it->second;
  };
  if (field("format") != "histpol-checkpoint") throw Error("not a histpol checkpoint", in_file(path.string()));
  CheckpointState s;
  s.step = std::stoll(field("step"));
  s.adam_steps = std::stoll(field("adam_steps"));
  s.ema_updates = std::stoll(field("ema_updates"));
  s.config = field("config");
  if (s.config != expected_config)
    throw Error("the run was started with a different config or dataset",
                ErrorContext{path.string(), {}, "config", "resume with the same flags and config file, or start a new --out"});
  restore_parameters(file, params, path);
  restore(file, "optim.exp_avg", exp_avg, path);
  restore(file, "optim.exp_avg_sq", exp_avg_sq, path);
  if (ema_shadow) restore(file, "ema.shadow", *ema_shadow, path);
  const auto& train = file.at("log.train_loss");
  s.log.train.resize(static_cast<size_t>(train.numel()));
  std::memcpy(s.log.train.data(), train.data, train.nbytes);
  const auto& val = file.at("log.val_loss");
  std::vector<float> flat(static_cast<size_t>(val.numel()));
  std::memcpy(flat.data(), val.data, val.nbytes);
  for (size_t i = 0; i + 1 < flat.size(); i += 2) s.log.val.emplace_back(static_cast<int64_t>(flat[i]), flat[i + 1]);
  if (static_cast<int64_t>(s.log.train.size()) != s.step)
    throw Error("checkpoint log disagrees with its step count", in_file(path.string()));
  return s;
}

int64_t write_checkpoint_weights(const fs::path& path, const fs::path& out) {
  const safetensors::File file = safetensors::File::read(path);
  const auto& meta = file.metadata();
  const auto format = meta.find("format"), step = meta.find("step"), config = meta.find("config");
  if (format == meta.end() || format->second != "histpol-checkpoint" || step == meta.end() || config == meta.end())
    throw Error("not a histpol checkpoint", ErrorContext{path.string(), {}, {}, "pass a run directory made by histpol train"});
  nlohmann::json policy;
  try {
    policy = nlohmann::json::parse(config->second).at("policy");
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("the checkpoint's config is unreadable: ") + e.what(), ErrorContext{path.string(), {}, "config", {}});
  }
  const std::unique_ptr<policy::Policy> model = policy::make_policy(policy::PolicyConfig::from_json(policy, path.string()));
  nn::FlatParameters flat(*model);
  if (file.find("ema.shadow")) restore(file, "ema.shadow", flat.values(), path);  // laid out as the flat parameters
  else restore_parameters(file, flat, path);
  // As train's model.safetensors: the policy part of the resolved config, and the steps done.
  nn::save_safetensors(*model, out, {{"format", "histpol-model"}, {"config", policy.dump()}, {"steps", step->second}});
  return std::stoll(step->second);
}

}  // namespace histpol::trainers
