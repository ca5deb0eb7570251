// Scratch directories for tests. Every test process gets one root under the system temp
// directory and removes it when it exits, so repeated ctest runs do not fill the disk: the
// fixtures record, ingest and track whole episodes, and leaked copies once filled it.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

namespace histpol::test {

class ScratchRoot {
 public:
  ScratchRoot() : path_(std::filesystem::temp_directory_path() / ("histpol_test_" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScratchRoot() {
    std::error_code ignored;  // a destructor at exit must not throw; a leftover is harmless
    std::filesystem::remove_all(path_, ignored);
  }
  ScratchRoot(const ScratchRoot&) = delete;
  ScratchRoot& operator=(const ScratchRoot&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// The process's root. Function-local statics that call this first (the cached fixtures) are
// destroyed before it, so the root outlives every user.
inline const std::filesystem::path& scratch_root() {
  static const ScratchRoot root;
  return root.path();
}

// An empty directory `name` under the root (emptied if a test already used it).
inline std::filesystem::path scratch_dir(const std::string& name) {
  const std::filesystem::path dir = scratch_root() / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// A path `name` under the root that does not exist yet (for outputs that must be created).
inline std::filesystem::path scratch_path(const std::string& name) {
  const std::filesystem::path p = scratch_root() / name;
  std::filesystem::remove_all(p);
  return p;
}

}  // namespace histpol::test
