// `histpol validate`: checks every invariant of a store and lists all violations.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace histpol {
class ProgressBar;
}

namespace histpol::store {

struct ValidateOptions {
  bool decode_images = true;   // decode every frame (depth range, colour decodability); else CRC only
  double max_depth_m = 10.0;   // depth beyond this is out of range for tabletop RGB-D
  double max_gripper_m = 0.2;
  int64_t sync_tolerance_ms = 100;
  int jobs = 2;
};

struct Violation {
  std::string episode;   // empty for store-level problems
  std::string file;
  std::optional<int64_t> frame;
  std::string field;
  std::string message;
  std::string to_string() const;
};

struct ValidateSummary {
  int episodes = 0;
  int64_t frames = 0;
  double elapsed_s = 0;
  std::vector<Violation> violations;
  bool ok() const { return violations.empty(); }
};

ValidateSummary validate_store(const std::filesystem::path& root, const ValidateOptions& options,
                               ProgressBar* progress = nullptr);

}  // namespace histpol::store
