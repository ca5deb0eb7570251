// `histpol inspect STORE`: a table of episodes (frames, duration, fps, sync gaps), JSON for
// machines, and a contact sheet PNG for people.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli/cli_common.hpp"
#include "formats/store/store_inspect.hpp"
#include "libcore/base/error.hpp"

namespace histpol::cli {
namespace {

struct InspectArgs {
  std::string store;
  std::string episode;
  std::string sheet;
  std::string camera;
  bool json = false;
};

int run_inspect(const InspectArgs& args) {
  const store::Store s = store::Store::open(args.store);
  std::vector<std::string> names = s.episode_names();
  if (!args.episode.empty()) {
    if (std::find(names.begin(), names.end(), args.episode) == names.end())
      throw Error("no episode named '" + args.episode + "'", ErrorContext{args.store, {}, "episode", "run histpol inspect STORE to list them"});
    names = {args.episode};
  }
  std::vector<store::EpisodeStats> stats;
  for (const auto& n : names) stats.push_back(store::episode_stats(s.episode(n)));
  if (args.json) {
    nlohmann::json j;
    j["store"] = args.store;
    j["manifest"] = store::to_json(s.manifest());
    j["episodes"] = nlohmann::json::array();
    for (const auto& e : stats)
      j["episodes"].push_back({{"name", e.name}, {"task", e.task}, {"success", e.success}, {"frames", e.frames},
                               {"preloaded_frames", e.preloaded_frames}, {"duration_s", e.duration_s}, {"fps", e.fps},
                               {"max_sync_gap_ms", e.max_sync_gap_ms}, {"max_frame_interval_ms", e.max_frame_interval_ms},
                               {"dropped_frames", e.dropped_frames}, {"cameras", e.cameras}});
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("store %s: %zu episodes, robot %s, source %s, %zu cameras\n", args.store.c_str(), names.size(),
                s.manifest().robot.c_str(), s.manifest().source_format.c_str(), s.manifest().cameras.size());
    std::printf("%-32s %-14s %7s %8s %10s %6s %9s %9s %8s\n", "episode", "task", "frames", "preload", "duration", "fps",
                "sync_gap", "max_dt", "dropped");
    int64_t total = 0;
    for (const auto& e : stats) {
      std::printf("%-32s %-14s %7lld %8lld %9.2fs %6.1f %7lldms %7lldms %8lld\n", e.name.c_str(), e.task.substr(0, 14).c_str(),
                  static_cast<long long>(e.frames), static_cast<long long>(e.preloaded_frames), e.duration_s, e.fps,
                  static_cast<long long>(e.max_sync_gap_ms), static_cast<long long>(e.max_frame_interval_ms),
                  static_cast<long long>(e.dropped_frames));
      total += e.frames;
    }
    std::printf("total frames: %lld\n", static_cast<long long>(total));
  }
  if (!args.sheet.empty()) {
    if (names.empty()) throw Error("store has no episodes for a contact sheet", in_file(args.store));
    store::ContactSheetOptions options;
    options.camera = args.camera;
    store::write_contact_sheet(s.episode(names.front()), args.sheet, options);
    std::fprintf(stderr, "contact sheet of %s written to %s\n", names.front().c_str(), args.sheet.c_str());
  }
  return kExitOk;
}

void register_inspect(CLI::App& root, CommandList& commands) {
  auto args = std::make_shared<InspectArgs>();
  CLI::App* app = root.add_subcommand("inspect", "Summarise an episode store; optionally draw a contact sheet");
  app->add_option("STORE", args->store, "Episode store")->required();
  app->add_option("--episode", args->episode, "Only this episode (also picks the contact sheet's episode)");
  app->add_option("--sheet", args->sheet, "Write a contact sheet PNG (colour, depth, TCP and gripper plot)");
  app->add_option("--camera", args->camera, "Camera for the contact sheet (default: the first)");
  app->add_flag("--json", args->json, "Print the table as JSON");
  commands.push_back({app, [args] { return run_inspect(*args); }});
}

}  // namespace
HISTPOL_REGISTER_COMMAND(30, register_inspect);
}  // namespace histpol::cli
