// Checkpoint weights -> a temporary model file beside the bundle -> the ordinary export.
#include "trainers/src/export_checkpoint.hpp"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "libcore/base/error.hpp"
#include "libcore/policy/policy.hpp"
#include "trainers/src/checkpoint.hpp"

namespace histpol::trainers {
namespace fs = std::filesystem;

CheckpointExport export_checkpoint(const policy::ExportOptions& o) {
  const fs::path checkpoint = o.run / "checkpoint.safetensors";
  if (!fs::exists(checkpoint))
    throw Error("the run has no checkpoint to export", ErrorContext{o.run.string(), {}, {}, "pass a run directory made by histpol train"});
  const fs::path config_path = o.run / "config.json";
  std::ifstream in(config_path);
  if (!in) throw Error("cannot read the run's config", ErrorContext{config_path.string(), {}, {}, "pass a run directory made by histpol train"});
  nlohmann::json run;
  try {
    run = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("the run's config is not JSON: ") + e.what(), ErrorContext{config_path.string(), {}, {}, {}});
  }
  const auto model = policy::make_policy(policy::PolicyConfig::from_json(run.at("policy"), config_path.string()));
  // Beside the bundle, so a crash leaves nothing inside it; removed whatever happens.
  fs::path weights = o.out;
  weights += ".checkpoint-weights.safetensors";
  if (weights.has_parent_path()) fs::create_directories(weights.parent_path());
  struct Remove {
    fs::path path;
    ~Remove() {
      std::error_code ignored;
      fs::remove(path, ignored);
    }
  } remove{weights};
  CheckpointExport result;
  result.step = write_checkpoint_weights(checkpoint, *model, weights);
  policy::ExportOptions with = o;
  with.weights = weights;
  result.summary = policy::export_bundle(with);
  return result;
}

}  // namespace histpol::trainers
