// Ingest orchestration: resolve the format, discover episodes, plan and write each one, and keep
// going past bad episodes when asked.
#include "formats/ingest/ingest.hpp"

#include <chrono>

#include "formats/ingest/episode_plan.hpp"
#include "formats/store/store.hpp"
#include "libcore/base/error.hpp"
#include "libcore/base/progress.hpp"

namespace histpol::ingest {
namespace fs = std::filesystem;

namespace {

bool has_video_camera(const fs::path& root) {
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(root, ec); it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (it.depth() > 3) it.disable_recursion_pending();
    if (it->path().filename() == "color.mp4") return true;
  }
  return false;
}

std::string resolve_format(const IngestOptions& options) {
  if (options.format == "rise" || options.format == "rh20t") return options.format;
  if (options.format != "auto")
    throw Error("unknown --format '" + options.format + "'", ErrorContext{"", {}, "format", "use auto, rise or rh20t"});
  if (!fs::is_directory(options.source))
    throw Error("source directory not found", ErrorContext{options.source.string(), {}, {}, "pass the folder holding the recordings"});
  return has_video_camera(options.source) ? "rh20t" : "rise";
}

void finish_cameras(EpisodePlan& plan) {
  const size_t n = plan.timestamp_ms.size();
  const double duration_s = n > 1 ? (plan.timestamp_ms.back() - plan.timestamp_ms.front()) / 1000.0 : 0.0;
  const double fps = duration_s > 0 ? static_cast<double>(n - 1) / duration_s : 0.0;
  for (auto& c : plan.cameras) c.info.fps = fps;
  plan.meta.cameras.clear();
  for (const auto& c : plan.cameras) plan.meta.cameras.push_back(c.info);
}

}  // namespace

IngestSummary run_ingest(const IngestOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  IngestSummary summary;
  summary.format = resolve_format(options);
  {
    // The store must not live inside the source tree: sources are never modified.
    const std::string src = fs::weakly_canonical(options.source).string() + "/";
    const std::string out = fs::weakly_canonical(options.out).string() + "/";
    if (out.rfind(src, 0) == 0)
      throw Error("--out lies inside the source directory; sources are never modified",
                  ErrorContext{options.out.string(), {}, "out", "write the store somewhere outside " + options.source.string()});
  }
  const bool rise = summary.format == "rise";
  const std::vector<SourceEpisode> episodes = rise ? discover_rise(options.source) : discover_rh20t(options.source);
  summary.episodes_found = static_cast<int>(episodes.size());
  if (episodes.empty())
    throw Error("no " + summary.format + " episodes found", ErrorContext{options.source.string(), {}, {},
                                                                         rise ? "expected <episode>/cam_<serial>/color/<ms>.png with timestamp.txt"
                                                                              : "expected <scene>/cam_<serial>/color.mp4 with metadata.json"});

  // Plan everything first: bad episodes are found before any pixels are copied, and the
  // progress bar knows the total.
  std::vector<EpisodePlan> plans;
  for (const SourceEpisode& ep : episodes) {
    if (!options.force && store::episode_exists(options.out, ep.name)) {
      ++summary.episodes_already_present;
      continue;
    }
    try {
      EpisodePlan plan = rise ? plan_rise(ep, options) : plan_rh20t(ep, options);
      finish_cameras(plan);
      plans.push_back(std::move(plan));
    } catch (const Error& e) {
      if (!options.skip_bad) throw e.with_context(ErrorContext{ep.dir.string(), {}, {}, "or pass --skip-bad to ingest the good episodes"});
      summary.bad.push_back({ep.name, e.what()});
    }
  }

  int64_t total_frames = 0;
  for (const auto& p : plans) total_frames += static_cast<int64_t>(p.timestamp_ms.size());
  if (!plans.empty()) {
    store::Manifest manifest;
    manifest.robot = options.robot;
    manifest.source_format = summary.format;
    manifest.cameras = plans.front().meta.cameras;
    store::ensure_store(options.out, manifest);
  }
  ProgressBar progress("ingest", total_frames, "frames", options.progress);
  for (const EpisodePlan& plan : plans) {
    try {
      store::Manifest manifest;
      manifest.robot = options.robot;
      manifest.source_format = summary.format;
      manifest.cameras = plan.meta.cameras;
      store::ensure_store(options.out, manifest);  // records new calibrations first
      summary.frames_written += write_plan(plan, options, &progress);
      ++summary.episodes_written;
      for (const auto& [reason, n] : plan.dropped) summary.dropped[reason] += n;
      for (const auto& note : plan.notes)
        if (std::find(summary.notes.begin(), summary.notes.end(), note) == summary.notes.end()) summary.notes.push_back(note);
    } catch (const Error& e) {
      if (!options.skip_bad) throw e.with_context(ErrorContext{plan.source.string(), {}, {}, "or pass --skip-bad to ingest the good episodes"});
      summary.bad.push_back({plan.name, e.what()});
    }
  }
  progress.finish();
  summary.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace histpol::ingest
