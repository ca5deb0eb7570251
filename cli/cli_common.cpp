// Terminal detection for progress output.
#include "cli/cli_common.hpp"

#include <unistd.h>

#include <cstdlib>

namespace histpol::cli {

std::vector<Registration>& registry() {
  static std::vector<Registration> list;
  return list;
}

bool progress_enabled(bool quiet) {
  if (quiet) return false;
  if (const char* force = std::getenv("HISTPOL_PROGRESS")) return std::string(force) != "0";
  return ::isatty(STDERR_FILENO) != 0;
}

}  // namespace histpol::cli
