// Paths shared by the formats tests: committed fixtures (scratch directories: tests/support/scratch.hpp).
#pragma once

#include <filesystem>
#include <string>

#include "tests/support/scratch.hpp"  // scratch_dir

namespace histpol::test {

inline std::filesystem::path fixture(const std::string& name) {
  return std::filesystem::path(HISTPOL_SOURCE_DIR) / "tests/formats/data" / name;
}

}  // namespace histpol::test
