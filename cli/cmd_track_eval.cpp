// `histpol track-eval STORE`: tracker accuracy against the simulator's ground truth.
#include <cstdio>
#include <iostream>

#include "cli/cli_common.hpp"
#include "libcore/trackeval/oracle_tracks.hpp"
#include "libcore/trackeval/track_eval.hpp"

namespace histpol::cli {
namespace {

struct TrackEvalArgs {
  trackeval::EvalOptions options;
  std::string write_oracle;  // non-empty: write oracle tracks under this variant name instead of scoring
  bool json = false;
};

void print_row(const std::string& name, const trackeval::Counts& c) {
  const auto m = trackeval::Metrics::from(c);
  std::printf("%-28s %8.1f %8.1f %8.1f %8.1f %8.1f %8.1f %10lld\n", name.c_str(), 100 * m.within_1cm, 100 * m.within_2cm,
              100 * m.within_4cm, 100 * m.apd_3d, 100 * m.oa, 100 * m.aj_3d, static_cast<long long>(m.points));
}

int run_write_oracle(const TrackEvalArgs& a) {
  trackeval::OracleOptions o;
  o.store = a.options.store;
  o.source_variant = a.options.variant;
  o.variant = a.write_oracle;
  o.ground_truth = a.options.ground_truth;
  o.episodes = a.options.episodes;
  const trackeval::OracleSummary s = trackeval::write_oracle_tracks(o);
  if (a.json) {
    std::cout << nlohmann::json{{"episodes", s.episodes}, {"points", s.points}, {"relocated_points", s.relocated_points},
                                {"variant", o.variant}, {"source_variant", o.source_variant}}.dump(2)
              << "\n";
  } else {
    std::printf("oracle tracks: %d episodes, %d query points of tracks_%s followed by ground truth -> tracks_%s.safetensors "
                "(%d query pixels moved onto their object)\n",
                s.episodes, s.points, o.source_variant.c_str(), o.variant.c_str(), s.relocated_points);
  }
  return kExitOk;
}

int run_track_eval(const TrackEvalArgs& a) {
  if (!a.write_oracle.empty()) return run_write_oracle(a);
  const trackeval::EvalReport r = trackeval::evaluate_tracks(a.options);
  if (a.json) {
    std::cout << r.to_json().dump(2) << "\n";
    return kExitOk;
  }
  std::printf("track-eval (%s): %d episodes, %d points not on any object\n", a.options.variant.c_str(), r.episodes, r.untracked_points);
  std::printf("%-28s %8s %8s %8s %8s %8s %8s %10s\n", "", "<1cm%", "<2cm%", "<4cm%", "APD3D", "OA", "AJ3D", "pt-frames");
  for (const auto& [task, c] : r.by_task) print_row(task, c);
  for (const auto& [object, c] : r.by_object) print_row("  " + object, c);
  print_row("all", r.total);
  return kExitOk;
}

void register_track_eval(CLI::App& root, CommandList& commands) {
  auto a = std::make_shared<TrackEvalArgs>();
  CLI::App* app = root.add_subcommand("track-eval", "Score tracks against the simulator's ground truth");
  app->add_option("STORE", a->options.store, "Episode store ingested from a `histpol sim record` folder")->required();
  app->add_option("--variant", a->options.variant, "Tracks to score (tracks_<variant>.safetensors)")->capture_default_str();
  app->add_option("--ground-truth", a->options.ground_truth, "Ground-truth folder (default: beside the recording)");
  app->add_option("--episode", a->options.episodes, "Only these episodes (repeatable)");
  app->add_option("--write-oracle", a->write_oracle,
                  "Instead of scoring: write the true trajectories of --variant's query points as tracks_<NAME> "
                  "(an upper bound for policies; deploy then tracks with the simulator's ground truth)");
  app->add_flag("--json", a->json, "Print the report as JSON");
  commands.push_back({app, [a] { return run_track_eval(*a); }});
}

}  // namespace
HISTPOL_REGISTER_COMMAND(55, register_track_eval);
}  // namespace histpol::cli
