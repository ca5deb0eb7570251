// `histpol ingest SRC --out STORE`: RISE / RH20T demonstrations into a validated episode store.
#include <cstdio>
#include <iostream>

#include "cli/cli_common.hpp"
#include <nlohmann/json.hpp>

#include "formats/ingest/ingest.hpp"
#include "libcore/base/error.hpp"

namespace histpol::cli {
namespace {

struct IngestArgs {
  ingest::IngestOptions options;
  std::vector<std::string> depth_scales;
  bool quiet = false;
  bool json = false;
};

int run_ingest(IngestArgs& args) {
  for (const std::string& spec : args.depth_scales) {
    const auto eq = spec.find('=');
    double value = 0;
    try {
      if (eq != std::string::npos) value = std::stod(spec.substr(eq + 1));
    } catch (...) {
      value = 0;
    }
    if (eq == std::string::npos || value <= 0)
      throw Error("--depth-scale expects SERIAL=UNITS_PER_METRE, got '" + spec + "'", ErrorContext{"", {}, "depth-scale", "e.g. --depth-scale 750612070851=1000"});
    args.options.depth_scale_overrides[spec.substr(0, eq)] = value;
  }
  args.options.progress = progress_enabled(args.quiet);
  const ingest::IngestSummary s = ingest::run_ingest(args.options);
  if (args.json) {
    nlohmann::json j;
    j["format"] = s.format;
    j["episodes_found"] = s.episodes_found;
    j["episodes_written"] = s.episodes_written;
    j["episodes_already_present"] = s.episodes_already_present;
    j["frames_written"] = s.frames_written;
    j["dropped_frames"] = s.dropped;
    j["bad_episodes"] = nlohmann::json::array();
    for (const auto& b : s.bad) j["bad_episodes"].push_back({{"episode", b.name}, {"reason", b.reason}});
    j["notes"] = s.notes;
    j["elapsed_s"] = s.elapsed_s;
    j["frames_per_s"] = s.frames_per_s();
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("ingest (%s): %d episodes written, %d already present, %d bad; %lld frames in %.2f s (%.0f frames/s)\n",
                s.format.c_str(), s.episodes_written, s.episodes_already_present, static_cast<int>(s.bad.size()),
                static_cast<long long>(s.frames_written), s.elapsed_s, s.frames_per_s());
    int64_t dropped = 0;
    for (const auto& [reason, n] : s.dropped) dropped += n;
    std::printf("dropped frames: %lld\n", static_cast<long long>(dropped));
    for (const auto& [reason, n] : s.dropped) std::printf("  %6lld  %s\n", static_cast<long long>(n), reason.c_str());
    for (const auto& note : s.notes) std::printf("note: %s\n", note.c_str());
    for (const auto& b : s.bad) std::printf("bad episode %s: %s\n", b.name.c_str(), b.reason.c_str());
  }
  return s.bad.empty() ? kExitOk : kExitFailure;
}

void register_ingest(CLI::App& root, CommandList& commands) {
  auto args = std::make_shared<IngestArgs>();
  CLI::App* app = root.add_subcommand("ingest", "Ingest RISE / RH20T demonstrations into an episode store");
  app->add_option("SRC", args->options.source, "Folder of recordings (a task folder or one episode)")->required();
  app->add_option("--out", args->options.out, "Episode store to create or complete")->required();
  app->add_option("--format", args->options.format, "Source layout")->check(CLI::IsMember({"auto", "rise", "rh20t"}))->capture_default_str();
  app->add_option("--jobs", args->options.jobs, "Worker threads for frame I/O")->check(CLI::Range(1, 64))->capture_default_str();
  app->add_option("--camera", args->options.cameras, "Camera serial to ingest (repeatable; default all)");
  app->add_flag("--skip-bad", args->options.skip_bad, "Ingest the good episodes and list the bad ones");
  app->add_flag("--force", args->options.force, "Re-ingest episodes already in the store");
  app->add_option("--sync-tolerance-ms", args->options.sync_tolerance_ms, "Camera/low-dim sync tolerance")->capture_default_str();
  app->add_option("--inhand-serial", args->options.inhand_serial, "Serial of the in-hand (wrist) camera")->capture_default_str();
  app->add_option("--depth-scale", args->depth_scales, "SERIAL=UNITS_PER_METRE for cameras of unknown type");
  app->add_option("--robot", args->options.robot, "Robot name recorded in the manifest")->capture_default_str();
  app->add_flag("--quiet", args->quiet, "No progress bar");
  app->add_flag("--json", args->json, "Print the summary as JSON");
  commands.push_back({app, [args] { return run_ingest(*args); }});
}

}  // namespace
HISTPOL_REGISTER_COMMAND(10, register_ingest);
}  // namespace histpol::cli
