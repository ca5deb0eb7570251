// `histpol sim record|view`: the built-in tabletop simulator's demonstrations and episode viewer.
#include <malloc.h>

#include <cstdio>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "cli/cli_common.hpp"
#include "libcore/base/error.hpp"
#include "libcore/base/progress.hpp"
#include "libcore/sim/record.hpp"
#include "libcore/sim/task.hpp"
#include "libcore/sim/view.hpp"

namespace histpol::cli {
namespace {

struct SimArgs {
  sim::RecordOptions record;
  sim::ViewOptions view;
  double handle_grasp_spread_mm = 0;
  double approach_offset_mm = 0;
  bool quiet = false;
  bool json = false;
  CLI::App* record_app = nullptr;
  CLI::App* view_app = nullptr;
};

std::string percent(double x) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%.0f%%", 100.0 * x);
  return buf;
}

int run_record(SimArgs& a) {
  // Each PNG encode allocates and frees zlib's ~300 KB state. With glibc's default 128 KB trim
  // threshold every free hands the memory back (madvise), and the TLB shootdowns that follow
  // across the recording threads cost ~10 % of the CPU (docs/benchmarks.md#simulator). Keep it.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  a.record.handle_grasp_spread_m = a.handle_grasp_spread_mm / 1000.0;
  a.record.approach_offset_m = a.approach_offset_mm / 1000.0;
  ProgressBar bar("sim record " + a.record.task, a.record.episodes, "episodes", progress_enabled(a.quiet));
  a.record.on_episode_done = [&bar](int) { bar.add(1); };
  const sim::RecordSummary s = sim::record(a.record);
  bar.finish();
  const auto& m = s.metrics;
  // What the recording shows beyond the decisions: closings that took nothing (the expert's
  // planned misses, the world's slips) and demonstrations that failed (`dataset --successful-only`).
  int closings = 0, empty_closings = 0;
  std::vector<std::string> failed;
  for (const sim::EpisodeSummary& e : s.episodes) {
    for (const sim::GraspAttempt& g : e.result.grasp_attempts) ++closings, empty_closings += g.grasped ? 0 : 1;
    if (!e.success) failed.push_back(e.name);
  }
  if (a.json) {
    nlohmann::json j = {{"task", a.record.task}, {"episodes", s.episodes.size()}, {"frames", s.frames},
                        {"elapsed_s", s.seconds}, {"sr", m.sr}, {"da", m.da}, {"al", m.al},
                        {"accumulated_sr", m.accumulated_sr}, {"train_dir", s.train_dir.string()},
                        {"ground_truth_dir", a.record.ground_truth ? s.ground_truth_dir.string() : ""},
                        {"calib_dir", s.calib_dir.string()}, {"closings", closings},
                        {"empty_closings", empty_closings}, {"failed_episodes", failed}};
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("sim record (%s): %zu episodes, %lld frames in %.1f s (%.0f frames/s)\n", a.record.task.c_str(),
                s.episodes.size(), static_cast<long long>(s.frames), s.seconds, s.frames / std::max(s.seconds, 1e-9));
    std::printf("expert: SR %s  DA %s  AL %.2f; %d closings, %d of them on nothing\n", percent(m.sr).c_str(),
                percent(m.da).c_str(), m.al, closings, empty_closings);
    if (!failed.empty()) {
      std::printf("failed demonstrations (histpol dataset --successful-only leaves them out):");
      for (const auto& n : failed) std::printf(" %s", n.c_str());
      std::printf("\n");
    }
    std::printf("recording:    %s (calibration %s)\n", s.train_dir.string().c_str(), s.calib_dir.string().c_str());
    if (a.record.ground_truth) std::printf("ground truth: %s\n", s.ground_truth_dir.string().c_str());
  }
  return kExitOk;
}

int run_view(SimArgs& a) {
  a.view.handle_grasp_spread_m = a.handle_grasp_spread_mm / 1000.0;
  a.view.approach_offset_m = a.approach_offset_mm / 1000.0;
  const sim::ViewSummary s = sim::render_view(a.view);
  std::printf("sim view (%s, seed %llu): %d frames (%d pre-loaded) -> %s [%s]; success %s\n", a.view.task.c_str(),
              static_cast<unsigned long long>(a.view.seed), s.frames, s.preload_frames, a.view.out.string().c_str(),
              s.format.c_str(), s.success ? "yes" : "no");
  for (const auto& d : s.decisions)
    std::printf("  D%d %s: %s (frame %d)\n", d.index, d.correct ? "right" : "WRONG", d.choice.c_str(), d.frame);
  return kExitOk;
}

void add_common(CLI::App* app, std::string& task, int& width, int& height, double& fps, bool& wrist) {
  app->add_option("--task", task, "Task to stage")->required()->check(CLI::IsMember(sim::task_names()));
  app->add_option("--width", width, "Image width (px)")->check(CLI::Range(16, 4096))->capture_default_str();
  app->add_option("--height", height, "Image height (px)")->check(CLI::Range(16, 4096))->capture_default_str();
  app->add_option("--fps", fps, "Control and recording rate (Hz)")->check(CLI::Range(1.0, 60.0))->capture_default_str();
  app->add_flag("--wrist", wrist, "Also render the wrist camera (serial 043322070878)");
}

void register_sim(CLI::App& root, CommandList& commands) {
  auto a = std::make_shared<SimArgs>();
  CLI::App* sim_app = root.add_subcommand("sim", "Built-in tabletop simulator: record demonstrations, view episodes");
  sim_app->require_subcommand(1);

  CLI::App* rec = sim_app->add_subcommand("record", "Record expert demonstrations in the RISE layout (+ ground truth)");
  add_common(rec, a->record.task, a->record.width, a->record.height, a->record.fps, a->record.wrist_camera);
  rec->add_option("--episodes", a->record.episodes, "Number of episodes")->check(CLI::Range(1, 10000))->capture_default_str();
  rec->add_option("--first-episode", a->record.first_episode,
                  "Index of the first episode recorded, to extend a recording (episode k is episode_<k>, seed + k)")
      ->check(CLI::Range(0, 9999))
      ->capture_default_str();
  rec->add_option("--seed", a->record.seed, "Seed of episode 0 (episode k uses seed + k)")->capture_default_str();
  rec->add_option("--out", a->record.out, "Output folder (calib/, train/, ground_truth/)")->required();
  rec->add_option("--threads", a->record.threads, "Episodes recorded in parallel (0: twice the cores)")->check(CLI::Range(0, 256))->capture_default_str();
  rec->add_flag("--depth-noise", a->record.depth_noise, "Add realistic depth artefacts");
  rec->add_flag("--random-decisions", a->record.random_decisions, "Choose uniformly at decision points (a chance baseline)");
  rec->add_option("--handle-grasp-spread-mm", a->handle_grasp_spread_mm,
                  "Take handles (the shovel's) up to this far from their middle, uniformly (0: always the middle)")
      ->check(CLI::Range(0.0, 40.0))
      ->capture_default_str();
  rec->add_option("--approach-offset-mm", a->approach_offset_mm,
                  "Approach each pick from up to this far beside the object and correct on the way down (0: straight down)")
      ->check(CLI::Range(0.0, 60.0))
      ->capture_default_str();
  rec->add_option("--regrasp-probability", a->record.regrasp_probability,
                  "Each pick first closes 30-45 mm beside the object with this probability, then opens and takes it (0: never)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  rec->add_option("--slip-probability", a->record.slip_probability,
                  "Each closing on an object squeezes it 30-45 mm out of the fingers with this probability; "
                  "the expert sees the empty fingers and takes it again (0: never)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  rec->add_flag("!--no-ground-truth", a->record.ground_truth, "Skip the ground_truth/ folder");
  rec->add_flag("--quiet", a->quiet, "No progress bar");
  rec->add_flag("--json", a->json, "Print the summary as JSON");
  a->record_app = rec;

  CLI::App* view = sim_app->add_subcommand("view", "Render one episode as an MP4 video or a PNG strip");
  add_common(view, a->view.task, a->view.width, a->view.height, a->view.fps, a->view.wrist_camera);
  view->add_option("--seed", a->view.seed, "Episode seed")->capture_default_str();
  view->add_option("--out", a->view.out, "Output file: *.mp4 / *.avi for video, else a PNG strip")->required();
  view->add_option("--frames", a->view.strip_frames, "Frames in the PNG strip")->check(CLI::Range(1, 64))->capture_default_str();
  view->add_flag("--random-decisions", a->view.random_decisions, "Choose uniformly at decision points");
  view->add_option("--until", a->view.strip_until, "PNG strip: spread the frames over 0..F only (default: the whole episode)")
      ->check(CLI::Range(0, 1000000));
  view->add_option("--handle-grasp-spread-mm", a->handle_grasp_spread_mm, "As sim record's")->check(CLI::Range(0.0, 40.0));
  view->add_option("--approach-offset-mm", a->approach_offset_mm, "As sim record's")->check(CLI::Range(0.0, 60.0));
  view->add_option("--regrasp-probability", a->view.regrasp_probability, "As sim record's")->check(CLI::Range(0.0, 1.0));
  view->add_option("--slip-probability", a->view.slip_probability, "As sim record's")->check(CLI::Range(0.0, 1.0));
  a->view_app = view;

  commands.push_back({sim_app, [a] { return a->record_app->parsed() ? run_record(*a) : run_view(*a); }});
}

}  // namespace

HISTPOL_REGISTER_COMMAND(40, register_sim);

}  // namespace histpol::cli
