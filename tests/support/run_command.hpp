// Runs a shell command the way a user would, for tests of the executable and the scripts: its
// exit code, stdout and stderr (kept apart, so a test can assert what went where).
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

#include "libcore/base/atomic_file.hpp"
#include "tests/support/scratch.hpp"

namespace histpol::test {

struct CommandResult {
  int code = -1;  // the exit code; -1 when it did not exit normally
  std::string out, err;
};

inline CommandResult run_command(const std::string& command) {
  static int counter = 0;
  const std::filesystem::path err_file = scratch_root() / ("command_err_" + std::to_string(counter++));
  CommandResult r;
  FILE* pipe = popen((command + " 2>" + err_file.string()).c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.out.append(buf.data(), n);
  const int status = pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = read_file(err_file);
  std::filesystem::remove(err_file);
  return r;
}

}  // namespace histpol::test
