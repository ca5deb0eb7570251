// `histpol train DS --policy P --out RUN [--config FILE] [--resume]`: fit a policy to a dataset.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli/cli_common.hpp"
#include "trainers/src/train.hpp"

namespace histpol::cli {
namespace {

struct TrainArgs {
  trainers::TrainOptions options;
  int64_t steps = 0, batch_size = 0, history_window = -1, threads = 0;
  double lr = 0;
  int64_t seed = -1;
  bool no_drop = false;
  bool quiet = false;
  bool json = false;
};

int run_train(TrainArgs& a) {
  auto& o = a.options;
  o.progress = progress_enabled(a.quiet);
  auto& t = o.train_overrides;
  if (a.steps > 0) t["steps"] = a.steps;
  if (a.batch_size > 0) t["batch_size"] = a.batch_size;
  if (a.lr > 0) t["lr"] = a.lr;
  if (a.seed >= 0) t["seed"] = a.seed;
  if (a.threads > 0) t["threads"] = a.threads;
  if (a.no_drop) t["random_drop"] = false;
  if (a.history_window >= 0) o.policy_overrides["track"]["history_window"] = a.history_window;
  const trainers::TrainSummary s = trainers::run_training(o);
  if (a.json) {
    std::cout << nlohmann::json{{"policy", s.config.policy}, {"steps", s.steps}, {"resumed_from", s.resumed_from},
                                {"train_loss", s.train_loss}, {"val_loss", s.val_loss}, {"seconds", s.seconds},
                                {"steps_per_s", s.steps_per_s}, {"parameters", s.parameters}, {"run", o.out.string()},
                                {"warnings", s.warnings}}.dump(2)
              << "\n";
  } else {
    std::printf("train %s: %lld steps%s, %lld parameters, train loss %.4f, val loss %s, %.1f s (%.2f steps/s) -> %s\n",
                s.config.policy.c_str(), static_cast<long long>(s.steps),
                s.resumed_from > 0 ? (" (resumed at " + std::to_string(s.resumed_from) + ")").c_str() : "",
                static_cast<long long>(s.parameters), s.train_loss, s.val_loss >= 0 ? std::to_string(s.val_loss).c_str() : "n/a",
                s.seconds, s.steps_per_s, o.out.string().c_str());
  }
  return kExitOk;
}

void register_train(CLI::App& root, CommandList& commands) {
  auto a = std::make_shared<TrainArgs>();
  auto& o = a->options;
  CLI::App* app = root.add_subcommand("train", "Train a policy (HistACT/HistDP/HistRISE or ACT/DP/RISE) on a track dataset");
  app->add_option("DS", o.dataset, "Track dataset (histpol dataset)")->required();
  app->add_option("--policy", o.policy, "Policy")
      ->check(CLI::IsMember({"hist-act", "hist-dp", "hist-rise", "act", "dp", "rise"}))
      ->capture_default_str();
  app->add_option("--out", o.out, "Run directory (checkpoints, config, loss curve)")->required();
  app->add_option("--config", o.config_file, "JSON config: {\"policy\": {...}, \"train\": {...}} (docs/policies.md)");
  app->add_flag("--resume", o.resume, "Continue the run in --out from its last checkpoint");
  app->add_option("--steps", a->steps, "Optimizer steps (overrides the config)");
  app->add_option("--batch-size", a->batch_size, "Batch size (overrides the config)");
  app->add_option("--lr", a->lr, "Peak learning rate (overrides the config)");
  app->add_option("--seed", a->seed, "Seed (overrides the config)");
  app->add_option("--threads", a->threads, "Threads (overrides the config)");
  app->add_option("--history-window", a->history_window, "Only the last h track frames (0: full history)");
  app->add_flag("--no-drop", a->no_drop, "Disable random-drop augmentation (ablation)");
  app->add_flag("--quiet", a->quiet, "No progress bar");
  app->add_flag("--json", a->json, "Print the summary as JSON");
  commands.push_back({app, [a] { return run_train(*a); }});
}

}  // namespace
HISTPOL_REGISTER_COMMAND(70, register_train);
}  // namespace histpol::cli
