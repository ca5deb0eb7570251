// histpol entry point: parses the subcommand, runs it, and turns errors into exit codes.
#include <algorithm>
#include <cstdio>
#include <iostream>

#include "cli/cli_common.hpp"
#include "libcore/base/error.hpp"

using namespace histpol::cli;

namespace {

CLI::App* find_subcommand(CLI::App& root, const std::string& name) {
  for (CLI::App* sub : root.get_subcommands({}))
    if (sub->get_name() == name) return sub;
  return nullptr;
}

// The root's own help; App::help() would delegate to a parsed subcommand.
std::string root_help(CLI::App& root) {
  return root.get_formatter()->make_help(&root, "histpol", CLI::AppFormatMode::Normal);
}

// Prints the most specific usage (the failing subcommand's, else the root's) to stderr.
void print_usage(CLI::App& root) {
  CLI::App* target = &root;
  for (CLI::App* sub : root.get_subcommands()) target = sub;
  std::cerr << (target == &root ? root_help(root) : target->help());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App root{"histpol: history-aware visuomotor policies via point tracking", "histpol"};
  root.set_version_flag("--version", std::string("histpol ") + HISTPOL_VERSION);
  root.require_subcommand(1);
  root.fallthrough(false);

  CommandList commands;
  auto registrations = registry();
  std::sort(registrations.begin(), registrations.end(),
            [](const Registration& a, const Registration& b) { return a.order < b.order; });
  for (const Registration& r : registrations) r.fn(root, commands);

  std::string help_topic;
  CLI::App* help = root.add_subcommand("help", "Show help for a subcommand");
  help->add_option("SUBCOMMAND", help_topic, "Subcommand to describe");

  if (argc > 1 && argv[1][0] != '-' && !find_subcommand(root, argv[1])) {
    std::cerr << "histpol: unknown subcommand '" << argv[1] << "'\n\n" << root_help(root);
    return kExitUsage;
  }
  try {
    root.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return root.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return root.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return root.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "histpol: " << e.what() << "\n\n";
    print_usage(root);
    return kExitUsage;
  }

  if (help->parsed()) {
    if (help_topic.empty()) {
      std::cout << root_help(root);
      return kExitOk;
    }
    CLI::App* sub = find_subcommand(root, help_topic);
    if (!sub) {
      std::cerr << "histpol: unknown subcommand '" << help_topic << "'\n\n" << root_help(root);
      return kExitUsage;
    }
    std::cout << sub->help();
    return kExitOk;
  }

  for (const Command& command : commands) {
    if (!command.app->parsed()) continue;
    try {
      return command.run();
    } catch (const histpol::Error& e) {
      std::cerr << "histpol " << command.app->get_name() << ": error: " << e.what() << "\n";
      return kExitFailure;
    } catch (const std::exception& e) {
      std::cerr << "histpol " << command.app->get_name() << ": internal error: " << e.what() << "\n";
      return kExitFailure;
    }
  }
  print_usage(root);
  return kExitUsage;
}
