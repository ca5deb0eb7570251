// `histpol deploy BUNDLE --robot sim:TASK`: closed-loop trials of a policy on the simulator
// through the deploy runtime (libcore/runtime, docs/deploy.md); `--compare` prints reports side
// by side as the paper's Table I.
#include <cstdio>
#include <iostream>
#include <memory>

#include "cli/cli_common.hpp"
#include "libcore/runtime/bundle_policy.hpp"
#include "libcore/base/error.hpp"
#include "libcore/runtime/deploy.hpp"
#include "libcore/runtime/scripted_policy.hpp"
#include "libcore/sim/task.hpp"

namespace histpol::cli {
namespace {

struct DeployArgs {
  runtime::DeployOptions options;
  std::string bundle;
  std::string scripted;
  std::string robot;
  std::string tracking = "sync";
  std::string ensemble = "act";
  std::string lag_fill;  // empty: the bundle's
  std::string act_latent;  // empty: the bundle's
  int inference_every = 0;  // 0: 4, or 1 for --scripted expert
  int width = 640, height = 480;  // --scripted: the rendered camera (bundles carry theirs)
  double grasp_assist_mm = 0;
  std::vector<std::string> compare;
  std::filesystem::path report;
  bool quiet = false, json = false;
  CLI::App* app = nullptr;
};

int usage(const DeployArgs& a, const std::string& message) {
  std::cerr << "histpol deploy: " << message << "\n\n" << a.app->help();
  return kExitUsage;
}

// The policy to deploy. `--scripted expert` wraps the simulator's expert.
std::unique_ptr<runtime::ChunkPolicy> make_policy(const DeployArgs& a) {
  if (a.scripted == "expert")
    return std::make_unique<runtime::ExpertChunkPolicy>(runtime::expert_policy_spec(a.options.task, a.width, a.height));
  return runtime::load_bundle_policy(a.bundle, a.lag_fill, a.act_latent);
}

int run_compare(const DeployArgs& a) {
  std::vector<runtime::DeployReport> reports;
  for (const auto& f : a.compare) reports.push_back(runtime::read_report(f));
  std::cout << runtime::format_table(reports) << "\n" << runtime::format_runtime_lines(reports);
  if (const std::string s = runtime::format_significance(reports); !s.empty()) std::cout << "\n" << s;
  return kExitOk;
}

int run_deploy(DeployArgs& a) {
  if (!a.compare.empty()) {
    if (!a.bundle.empty() || !a.scripted.empty()) return usage(a, "--compare prints saved reports; it takes no BUNDLE or --scripted");
    return run_compare(a);
  }
  if (a.bundle.empty() == a.scripted.empty()) return usage(a, "give exactly one of BUNDLE and --scripted expert");
  if (a.robot.rfind("sim:", 0) != 0) return usage(a, "--robot must be sim:TASK (the built-in simulator)");
  auto& o = a.options;
  o.task = a.robot.substr(4);
  const auto names = sim::task_names();
  if (std::find(names.begin(), names.end(), o.task) == names.end()) return usage(a, "unknown task '" + o.task + "'");
  o.runtime.tracking.mode = runtime::parse_tracking_mode(a.tracking);
  o.runtime.ensemble.mode = runtime::parse_ensemble_mode(a.ensemble);
  o.runtime.inference_every = a.inference_every > 0 ? a.inference_every : (a.scripted.empty() ? 4 : 1);
  o.bundle = a.bundle.empty() ? "scripted:" + a.scripted : a.bundle;
  o.progress = progress_enabled(a.quiet);
  o.grasp_assist_m = a.grasp_assist_mm / 1000.0;
  if (o.grasp_assist_m > 0 && !o.record.empty())
    return usage(a, "--record with --grasp-assist-mm would store rollouts of the assisted grasp, which no real gripper has; "
                    "record without the assist");
  std::unique_ptr<runtime::ChunkPolicy> policy = make_policy(a);
  const runtime::DeployReport r = runtime::run_deploy(o, *policy);
  if (!a.report.empty()) runtime::write_report(a.report, r);
  if (a.json) {
    std::cout << r.to_json().dump(2) << "\n";
  } else {
    std::cout << runtime::format_table({r}) << "\n" << runtime::format_runtime_lines({r});
    if (!a.report.empty()) std::cout << "report: " << a.report.string() << "\n";
    if (!o.record.empty()) std::cout << "rollouts: " << o.record.string() << "\n";
  }
  return kExitOk;
}

void register_deploy(CLI::App& root, CommandList& commands) {
  auto a = std::make_shared<DeployArgs>();
  auto& o = a->options;
  CLI::App* app = root.add_subcommand("deploy", "Run a policy closed-loop on the simulator: tracking, ensembling, safety, report");
  a->app = app;
  app->add_option("BUNDLE", a->bundle, "Exported policy bundle (histpol export)");
  app->add_option("--scripted", a->scripted, "Deploy a scripted policy instead of a bundle (upper bound)")
      ->check(CLI::IsMember({"expert"}));
  app->add_option("--robot", a->robot, "sim:TASK, e.g. sim:add_salt");
  app->add_option("--trials", o.trials, "Trials (trial k runs on seed + k)")->check(CLI::Range(1, 100000))->capture_default_str();
  app->add_option("--seed", o.seed, "Seed of trial 0 (default far from sim record's training seeds 0, 1, ...)")->capture_default_str();
  app->add_option("--tracking", a->tracking, "sync: track every frame before acting; async: tracker thread, batches")
      ->check(CLI::IsMember({"sync", "async"}))->capture_default_str();
  app->add_option("--track-step", o.runtime.tracking.track_step, "Async: frames per published track batch")
      ->check(CLI::Range(1, 1000))->capture_default_str();
  app->add_option("--lag-fill", a->lag_fill, "Frames not tracked yet: truncate the history, or hold the last tracked frame (default: the bundle's)")
      ->check(CLI::IsMember({"truncate", "hold"}));
  app->add_option("--act-latent", a->act_latent,
                  "ACT's CVAE latent at inference: zero (ACT's), or sample one per trial (default: the bundle's)")
      ->check(CLI::IsMember({"zero", "sample"}));
  app->add_option("--track-latency", o.runtime.tracking.latency_frames, "Async: extra frames before a batch is published")
      ->check(CLI::Range(0, 1000))->capture_default_str();
  app->add_option("--inference-every", a->inference_every, "Query the policy every N steps (default 4; 1 with --scripted)")
      ->check(CLI::Range(1, 1000));
  app->add_option("--ensemble", a->ensemble, "Temporal ensemble: act (exp(-k age)), new, old, avg, hato")
      ->check(CLI::IsMember({"act", "new", "old", "avg", "hato"}))->capture_default_str();
  app->add_option("--ensemble-k", o.runtime.ensemble.k, "act: weight exp(-k * age)")->capture_default_str();
  app->add_option("--ensemble-tau", o.runtime.ensemble.tau, "hato: weight tau^age")->capture_default_str();
  app->add_flag("--preload,!--no-preload", o.runtime.preload,
                "Feed the pre-loaded frames (guess tasks' human phase) to the tracker (default on)");
  app->add_option("--record", o.record, "Save every rollout as an episode of this store");
  app->add_option("--report", a->report, "Write the report as JSON (atomically)");
  app->add_option("--label", o.label, "Row name in the table (default: the policy name)");
  app->add_option("--width", a->width, "--scripted: camera width (px)")->check(CLI::Range(16, 4096))->capture_default_str();
  app->add_option("--height", a->height, "--scripted: camera height (px)")->check(CLI::Range(16, 4096))->capture_default_str();
  app->add_option("--max-episode-s", o.max_episode_s,
                  "A trial's robot phase ends after this long (0: twice the longest demonstration, at least 10 s)")
      ->capture_default_str();
  app->add_option("--idle-stop-s", o.idle_stop_s, "... or after this long at rest (within 2 cm, 3 deg, 2 mm of width of where the rest began)")->capture_default_str();
  app->add_option("--grasp-assist-mm", a->grasp_assist_mm,
                  "Diagnostic, not the benchmark: a closing also takes an object up to this far outside the grasp box, "
                  "centred, so later decisions are scored apart from grasp precision (table rows say so)")
      ->check(CLI::Range(0.0, 100.0))->capture_default_str();
  app->add_option("--slip-probability", o.slip_probability,
                  "A disturbance, not the benchmark: each closing squeezes its object 30-45 mm out of the fingers with this "
                  "probability, to see whether the policy takes it again (table rows say so)")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app->add_flag("--depth-noise", o.depth_noise,
               "Add the depth artefacts of sim record --depth-noise (deploy under the sensing the demonstrations had)");
  app->add_option("--compare", a->compare, "Print these reports side by side (Table I layout) and exit")->expected(1, -1);
  app->add_flag("--quiet", a->quiet, "No progress bar");
  app->add_flag("--json", a->json, "Print the report as JSON");
  commands.push_back({app, [a] { return run_deploy(*a); }});
}

}  // namespace
HISTPOL_REGISTER_COMMAND(90, register_deploy);
}  // namespace histpol::cli
