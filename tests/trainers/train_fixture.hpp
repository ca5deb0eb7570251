// A small tracked dataset (three 30-frame RISE-layout episodes, end-effector tracks) and a tiny
// policy config, for training, resume and export tests.
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "tests/support/scratch.hpp"  // scratch_path for run and bundle directories

namespace histpol::test {

// Built once per test binary under a temporary directory; returns the dataset directory.
const std::filesystem::path& tiny_dataset();
// Policy overrides that make a model train in milliseconds per step.
nlohmann::json tiny_policy();

// A tiny HistACT trained for 12 steps on tiny_dataset() and exported; built once per binary.
struct TinyExport {
  std::filesystem::path run, bundle;
};
const TinyExport& tiny_export();
// A tiny HistACT (tiny_policy() with `policy_extra` merged in) trained `steps` steps on
// tiny_dataset() and exported, to the scratch paths NAME_run and NAME_bundle.
TinyExport train_and_export_tiny(const std::string& name, const nlohmann::json& policy_extra = nlohmann::json::object(), int steps = 12);

}  // namespace histpol::test
