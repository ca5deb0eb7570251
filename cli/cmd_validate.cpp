// `histpol validate STORE`: lists every violated store invariant; exits 1 on any.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli/cli_common.hpp"
#include "formats/store/store_validate.hpp"
#include "libcore/base/progress.hpp"

namespace histpol::cli {
namespace {

struct ValidateArgs {
  std::string store;
  store::ValidateOptions options;
  bool quick = false;
  bool quiet = false;
  bool json = false;
};

int run_validate(const ValidateArgs& args) {
  store::ValidateOptions options = args.options;
  options.decode_images = !args.quick;
  ProgressBar progress("validate", 0, "frames", progress_enabled(args.quiet));
  const store::ValidateSummary s = store::validate_store(args.store, options, &progress);
  progress.finish();
  if (args.json) {
    nlohmann::json j;
    j["ok"] = s.ok();
    j["episodes"] = s.episodes;
    j["frames"] = s.frames;
    j["elapsed_s"] = s.elapsed_s;
    j["violations"] = nlohmann::json::array();
    for (const auto& v : s.violations) {
      nlohmann::json e{{"episode", v.episode}, {"file", v.file}, {"field", v.field}, {"message", v.message}};
      e["frame"] = v.frame ? nlohmann::json(*v.frame) : nlohmann::json();
      j["violations"].push_back(e);
    }
    std::cout << j.dump(2) << "\n";
  } else {
    for (const auto& v : s.violations) std::printf("%s\n", v.to_string().c_str());
    std::printf("validate: %d episodes, %lld frames, %zu violations (%.2f s)%s\n", s.episodes,
                static_cast<long long>(s.frames), s.violations.size(), s.elapsed_s, s.ok() ? ": OK" : "");
  }
  return s.ok() ? kExitOk : kExitFailure;
}

void register_validate(CLI::App& root, CommandList& commands) {
  auto args = std::make_shared<ValidateArgs>();
  CLI::App* app = root.add_subcommand("validate", "Check every invariant of an episode store");
  app->add_option("STORE", args->store, "Episode store")->required();
  app->add_flag("--quick", args->quick, "Check PNG structure and CRCs only; skip decoding frames");
  app->add_option("--max-depth-m", args->options.max_depth_m, "Depth beyond this is out of range")->capture_default_str();
  app->add_option("--jobs", args->options.jobs, "Worker threads")->check(CLI::Range(1, 64))->capture_default_str();
  app->add_flag("--quiet", args->quiet, "No progress bar");
  app->add_flag("--json", args->json, "Print the report as JSON");
  commands.push_back({app, [args] { return run_validate(*args); }});
}

}  // namespace
HISTPOL_REGISTER_COMMAND(20, register_validate);
}  // namespace histpol::cli
