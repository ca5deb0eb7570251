// Temp-then-rename file and directory publication.
#include "libcore/base/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>

#include "libcore/base/error.hpp"

namespace histpol {
namespace fs = std::filesystem;

namespace {
void fsync_path(const fs::path& path, int flags) {
  int fd = ::open(path.c_str(), flags);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}
}  // namespace

void write_file_atomic(const fs::path& path, std::span<const uint8_t> bytes, bool durable) {
  const fs::path tmp = path.string() + ".tmp-" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error("cannot create file: " + std::string(std::strerror(errno)), in_file(tmp));
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw Error("write failed (disk full?)", in_file(tmp));
    }
  }
  if (durable) fsync_path(tmp, O_RDONLY);
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error("cannot rename into place: " + ec.message(), in_file(path));
  }
}

void write_file_atomic(const fs::path& path, std::string_view text, bool durable) {
  write_file_atomic(path, std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()), durable);
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open file", ErrorContext{path.string(), {}, {}, "check the path exists and is readable"});
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return data;
}

StagedDirectory::StagedDirectory(fs::path final_path) : final_(std::move(final_path)) {
  staging_ = final_.parent_path() /
             (".staging-" + final_.filename().string() + "-" + std::to_string(::getpid()));
  std::error_code ec;
  fs::remove_all(staging_, ec);
  fs::create_directories(staging_, ec);
  if (ec) throw Error("cannot create staging directory: " + ec.message(), in_file(staging_));
}

StagedDirectory::~StagedDirectory() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(staging_, ec);
  }
}

void StagedDirectory::commit() {
  std::error_code ec;
  if (fs::exists(final_)) fs::remove_all(final_, ec);
  fs::rename(staging_, final_, ec);
  if (ec) throw Error("cannot publish directory: " + ec.message(), in_file(final_));
  fsync_path(final_.parent_path(), O_RDONLY | O_DIRECTORY);
  committed_ = true;
}

int StagedDirectory::remove_stale(const fs::path& parent) {
  int removed = 0;
  std::error_code ec;
  if (!fs::is_directory(parent, ec)) return 0;
  for (const auto& entry : fs::directory_iterator(parent, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(".staging-", 0) == 0 || name.find(".tmp-") != std::string::npos) {
      fs::remove_all(entry.path(), ec);
      ++removed;
    }
  }
  return removed;
}

}  // namespace histpol
