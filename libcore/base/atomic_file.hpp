// Crash-safe writes: data goes to a temporary sibling and is renamed into place, so a reader
// (or a re-run after kill -9) never sees a half-written file or directory.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>

namespace histpol {

// Writes `bytes` to `path` via `path.tmp-<pid>` + fsync + rename. `durable = false` skips the
// fsync: for files inside a staging directory that is itself published by one rename, where
// a crash discards the whole directory anyway.
void write_file_atomic(const std::filesystem::path& path, std::span<const uint8_t> bytes, bool durable = true);
void write_file_atomic(const std::filesystem::path& path, std::string_view text, bool durable = true);

// Reads a whole (small) file; throws histpol::Error naming the file when it cannot.
std::string read_file(const std::filesystem::path& path);

// A directory built under a hidden staging name and published by one rename.
// If the object is destroyed without commit() the staging directory is removed.
class StagedDirectory {
 public:
  explicit StagedDirectory(std::filesystem::path final_path);
  ~StagedDirectory();
  StagedDirectory(const StagedDirectory&) = delete;
  StagedDirectory& operator=(const StagedDirectory&) = delete;

  const std::filesystem::path& path() const { return staging_; }  // write here
  void commit();  // replaces final_path atomically (an old one is removed first)

  // Staging directories are named ".staging-<name>-<pid>"; this removes leftovers in `parent`
  // from killed runs.
  static int remove_stale(const std::filesystem::path& parent);

 private:
  std::filesystem::path final_;
  std::filesystem::path staging_;
  bool committed_ = false;
};

}  // namespace histpol
