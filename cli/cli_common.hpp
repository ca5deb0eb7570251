// Shared pieces of the CLI: the command registry and the exit-code conventions
// (0 ok, 1 runtime failure, 2 usage error).
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace histpol::cli {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

// One subcommand: registered on the root app, run after a successful parse.
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};

using CommandList = std::vector<Command>;

// Each cmd_*.cpp registers itself at static-initialisation time with
//   HISTPOL_REGISTER_COMMAND(order, register_fn)
// where register_fn(CLI::App& root, CommandList& commands) adds one subcommand. `order` sorts
// the help listing (pipeline order: ingest 10, validate 20, inspect 30, sim 40, track 50, ...).
using RegisterFn = void (*)(CLI::App& root, CommandList& commands);
struct Registration {
  int order;
  RegisterFn fn;
};
std::vector<Registration>& registry();
struct Registrar {
  Registrar(int order, RegisterFn fn) { registry().push_back({order, fn}); }
};
#define HISTPOL_CONCAT_INNER(a, b) a##b
#define HISTPOL_CONCAT(a, b) HISTPOL_CONCAT_INNER(a, b)
#define HISTPOL_REGISTER_COMMAND(order, fn) \
  static ::histpol::cli::Registrar HISTPOL_CONCAT(histpol_registrar_, __LINE__)(order, fn)

// Progress bars draw only when stderr is a terminal, unless forced.
bool progress_enabled(bool quiet);

}  // namespace histpol::cli
