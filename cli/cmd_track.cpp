// `histpol track STORE`: offline object-centric 3D point tracking of every episode.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli/cli_common.hpp"
#include "libcore/base/error.hpp"
#include "libcore/perception/track_stage.hpp"

namespace histpol::cli {
namespace {

struct TrackArgs {
  perception::TrackStageOptions options;
  std::string objects_file;
  bool auto_objects = false;
  std::string tracker = "3d";
  std::string sampling = "random";
  bool quiet = false;
  bool json = false;
};

int run_track(TrackArgs& a) {
  auto& o = a.options;
  if (!a.objects_file.empty() && a.auto_objects)
    throw Error("--objects and --auto exclude each other", ErrorContext{"", {}, "objects", "pick one way to select objects"});
  if (!a.objects_file.empty()) {
    o.objects = perception::ObjectSource::kPrompts;
    o.prompts = a.objects_file;
  } else if (a.auto_objects) {
    o.objects = perception::ObjectSource::kAuto;
  } else {
    o.objects = perception::ObjectSource::kGroundTruth;
  }
  o.tracker.kind = perception::parse_tracker(a.tracker);
  o.sampling.method = a.sampling == "farthest" ? perception::SamplingOptions::Method::kFarthest
                                               : perception::SamplingOptions::Method::kRandom;
  o.progress = progress_enabled(a.quiet);
  const perception::TrackStageSummary s = perception::run_track_stage(o);
  if (a.json) {
    nlohmann::json j = {{"episodes_tracked", s.episodes_tracked}, {"episodes_skipped", s.episodes_skipped},
                        {"frames", s.frames}, {"elapsed_s", s.elapsed_s}, {"tracking_s", s.tracking_s},
                        {"frames_per_s", s.frames_per_s()}, {"outputs", s.outputs}};
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("track (%s): %d episodes tracked, %d already tracked with this config; %lld frames in %.1f s (%.0f frames/s, "
                "%.2f ms/frame in the tracker)\n",
                a.tracker.c_str(), s.episodes_tracked, s.episodes_skipped, static_cast<long long>(s.frames), s.elapsed_s,
                s.frames_per_s(), s.frames ? 1000.0 * s.tracking_s / s.frames : 0.0);
  }
  return kExitOk;
}

void register_track(CLI::App& root, CommandList& commands) {
  auto a = std::make_shared<TrackArgs>();
  auto& o = a->options;
  CLI::App* app = root.add_subcommand("track", "Track K points per task object in 3D through every episode");
  app->add_option("STORE", o.store, "Episode store")->required();
  app->add_option("--objects", a->objects_file, "Prompt file (JSON: per object a name, box and/or points)");
  app->add_flag("--auto", a->auto_objects, "Select objects automatically: table plane + clustering");
  app->add_option("--ground-truth", o.ground_truth, "Simulator ground-truth folder (default: beside the recording)");
  app->add_option("--points-per-object,-K", o.sampling.points_per_object, "Points per object")->check(CLI::Range(1, 1000))->capture_default_str();
  app->add_option("--sampling", a->sampling, "Point sampling")->check(CLI::IsMember({"random", "farthest"}))->capture_default_str();
  app->add_option("--seed", o.sampling.seed, "Sampling seed")->capture_default_str();
  app->add_option("--tracker", a->tracker, "3d (default), 2d (LK only, ablation) or ee (end-effector points)")
      ->check(CLI::IsMember({"3d", "2d", "ee"}))->capture_default_str();
  app->add_option("--support-points", o.tracker.support_points, "Extra texture points per object for the motion fit")->capture_default_str();
  app->add_option("--camera", o.camera, "Camera to track in (default: the first fixed camera)");
  app->add_option("--variant", o.variant, "Name of the output (default: the tracker name)");
  app->add_option("--episode", o.episodes, "Only these episodes (repeatable)");
  app->add_option("--jobs", o.jobs, "Episodes tracked in parallel")->check(CLI::Range(1, 64))->capture_default_str();
  app->add_flag("--render", o.render, "Write tracks_<variant>.png: the tracks drawn over 6 frames");
  app->add_flag("--force", o.force, "Re-track episodes already tracked with the same config");
  app->add_flag("--quiet", a->quiet, "No progress bar");
  app->add_flag("--json", a->json, "Print the summary as JSON");
  commands.push_back({app, [a] { return run_track(*a); }});
}

}  // namespace
HISTPOL_REGISTER_COMMAND(50, register_track);
}  // namespace histpol::cli
