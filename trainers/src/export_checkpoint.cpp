// Checkpoint weights -> a temporary model file beside the bundle -> the ordinary export.
#include "trainers/src/export_checkpoint.hpp"

#include <filesystem>

#include "libcore/base/error.hpp"
#include "trainers/src/checkpoint.hpp"

namespace histpol::trainers {
namespace fs = std::filesystem;

CheckpointExport export_checkpoint(const policy::ExportOptions& o) {
  const fs::path checkpoint = o.run / "checkpoint.safetensors";
  if (!fs::exists(checkpoint))
    throw Error("the run has no checkpoint to export", ErrorContext{o.run.string(), {}, {}, "pass a run directory made by histpol train"});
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
  result.step = write_checkpoint_weights(checkpoint, weights);
  policy::ExportOptions with = o;
  with.weights = weights;
  result.summary = policy::export_bundle(with);
  return result;
}

}  // namespace histpol::trainers
