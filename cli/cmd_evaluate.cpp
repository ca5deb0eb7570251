// `histpol evaluate BUNDLE --dataset DS [--split val|train] [--lag N] [--json]`: open-loop action error.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli/cli_common.hpp"
#include "trainers/src/evaluate.hpp"

namespace histpol::cli {
namespace {

struct EvaluateArgs {
  trainers::EvaluateOptions options;
  bool quiet = false;
  bool json = false;
};

void print_row(const char* name, const trainers::ActionError& e) {
  std::printf("  %-22s %8.1f mm %8.2f deg %8.1f mm %10.4f\n", name, e.xyz_m * 1e3, e.rotation_deg, e.gripper_m * 1e3, e.l1_normalised);
}

void print_grasp_row(const char* name, const trainers::GraspTargetError& e) {
  if (e.predictions == 0) {
    std::printf("    %-30s %5d\n", name, 0);
    return;
  }
  std::printf("    %-30s %5lld   (%+4.0f, %+4.0f, %+4.0f) +- (%3.0f, %3.0f, %3.0f)   %6.1f mm   %4.0f %%\n", name,
              static_cast<long long>(e.predictions), e.bias_m[0] * 1e3, e.bias_m[1] * 1e3, e.bias_m[2] * 1e3, e.sd_m[0] * 1e3,
              e.sd_m[1] * 1e3, e.sd_m[2] * 1e3, e.median_horizontal_m * 1e3, e.within_15mm * 100);
}

int run_evaluate(EvaluateArgs& a) {
  a.options.progress = progress_enabled(a.quiet);
  const trainers::EvaluateResult r = trainers::evaluate_offline(a.options);
  if (a.json) {
    std::cout << r.to_json().dump(2) << "\n";
    return kExitOk;
  }
  std::printf("evaluate %s on %s (%lld samples, %lld episodes), open loop, tracks %d frames behind (%s):\n", r.policy.c_str(),
              r.split.c_str(), static_cast<long long>(r.samples), static_cast<long long>(r.episodes), r.lag, r.lag_fill.c_str());
  std::printf("  %-22s %11s %12s %11s %10s\n", "", "position", "rotation", "gripper", "L1 (norm)");
  print_row("all chunk steps", r.all);
  print_row("chunk step 0", r.first_step);
  print_row("episode start (reach)", r.episode_start);
  std::printf("  median chunk position error %.1f mm; by chunk step (mm):", r.median_xyz_m * 1e3);
  for (size_t k = 0; k < r.xyz_m_by_step.size(); k += 5) std::printf(" [%zu] %.1f", k, r.xyz_m_by_step[k] * 1e3);
  std::printf(" [%zu] %.1f\n", r.xyz_m_by_step.size() - 1, r.xyz_m_by_step.back() * 1e3);
  const auto& g = r.grasp_targets;
  if (g.closings > 0) {
    std::printf("  grasp targets: %lld demonstrated closings in %lld episodes, each predicted 2..%zu frames ahead; base axes:\n",
                static_cast<long long>(g.closings), static_cast<long long>(g.episodes), r.xyz_m_by_step.size() - 1);
    std::printf("    %-30s %5s   %-36s %9s   %s\n", "", "n", "bias (x, y, z) +- sd (mm)", "median xy", "xy <= 15 mm");
    print_grasp_row("at the closing's step", g.same_step);
    print_grasp_row("where the prediction closes", g.predicted_close);
    print_grasp_row("first closing, at its step", g.first_same_step);
    print_grasp_row("first closing, where it closes", g.first_predicted_close);
    const int H = static_cast<int>(r.xyz_m_by_step.size());
    const std::string near = "  ... 2-" + std::to_string(H / 2 - 1) + " frames ahead", far = "  ... " + std::to_string(H / 2) + "-" + std::to_string(H - 1) + " frames ahead";
    print_grasp_row(near.c_str(), g.first_near);
    print_grasp_row(far.c_str(), g.first_far);
    print_grasp_row("first closing, from the start", g.from_start);
    print_grasp_row("  ... where the start closes", g.from_start_predicted_close);
  }
  if (!r.anchors.choices.empty()) {
    const auto& c = r.anchors;
    std::printf("  object anchors: the largest weight of each chunk step (columns) by the object nearest the demonstrated TCP\n"
                "  (horizontally within %.0f mm, rows); %.1f %% of %lld steps chose an object there (or none where none is); strips in %s\n",
                trainers::AnchorProbe::kAtObjectM * 1e3, c.agreement * 100, static_cast<long long>(c.total), a.options.anchors_png.c_str());
    std::printf("    %-14s", "at \\ chosen");
    for (const auto& name : c.choices) std::printf(" %10s", name.c_str());
    std::printf("  %s\n", "mean weight on the row's choice");
    for (size_t d = 0; d < c.choices.size(); ++d) {
      std::printf("    %-14s", c.choices[d].c_str());
      for (int64_t v : c.steps[d]) std::printf(" %10lld", static_cast<long long>(v));
      std::printf("  %.2f\n", c.weight_on_demonstrated[d]);
    }
  }
  if (!r.denoising.empty()) {
    std::printf("  denoising probe, one-step x0 position error (mm) at timestep t, own / another sample's condition:\n");
    for (const auto& l : r.denoising)
      std::printf("    t=%-3d %8.1f %8.1f\n", l.timestep, l.own_condition_xyz_m * 1e3, l.other_condition_xyz_m * 1e3);
  }
  return kExitOk;
}

void register_evaluate(CLI::App& root, CommandList& commands) {
  auto a = std::make_shared<EvaluateArgs>();
  auto& o = a->options;
  CLI::App* app = root.add_subcommand("evaluate", "Open-loop action error of a bundle on a track dataset's episodes");
  app->add_option("BUNDLE", o.bundle, "Exported policy bundle (histpol export)")->required();
  app->add_option("--dataset", o.dataset, "Track dataset (histpol dataset), normalised like the bundle's")->required();
  app->add_option("--split", o.split, "Episodes to evaluate on")->check(CLI::IsMember({"val", "train"}))->capture_default_str();
  app->add_option("--max-samples", o.max_samples, "Evaluate this many evenly spaced samples (0: all)")->check(CLI::NonNegativeNumber);
  app->add_option("--lag", o.lag, "Drop every sample's newest N track frames (a tracker N frames behind)")->check(CLI::NonNegativeNumber);
  app->add_option("--lag-fill", o.lag_fill, "With --lag: truncate the history, or hold the last tracked frame (default: the bundle's)")
      ->check(CLI::IsMember({"truncate", "hold"}));
  app->add_option("--threads", o.threads, "Threads")->check(CLI::Range(1, 64))->capture_default_str();
  app->add_flag("--denoise", o.denoise, "Diffusion policies: one-step denoising error per noise level, with each sample's own and another's condition");
  app->add_option("--anchors", o.anchors_png, "Anchored HistACT: which object each predicted position is anchored to, as a table and strips in this PNG");
  app->add_flag("--quiet", a->quiet, "No progress bar");
  app->add_flag("--json", a->json, "Print the result as JSON");
  commands.push_back({app, [a] { return run_evaluate(*a); }});
}

}  // namespace
HISTPOL_REGISTER_COMMAND(85, register_evaluate);
}  // namespace histpol::cli
