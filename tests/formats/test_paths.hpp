// Paths shared by the formats tests: committed fixtures and scratch directories.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>

namespace histpol::test {

inline std::filesystem::path fixture(const std::string& name) {
  return std::filesystem::path(HISTPOL_SOURCE_DIR) / "tests/formats/data" / name;
}

inline std::filesystem::path scratch_dir(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() /
             ("histpol_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace histpol::test
