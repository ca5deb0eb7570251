// `histpol export RUN --out BUNDLE`: a self-contained bundle for the robot runtime.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli/cli_common.hpp"
#include "libcore/policy/bundle.hpp"
#include "trainers/src/export_checkpoint.hpp"

namespace histpol::cli {
namespace {

struct ExportArgs {
  policy::ExportOptions options;
  bool check = false;
  bool json = false;
  bool checkpoint = false;
};

int run_export(ExportArgs& a) {
  int64_t checkpoint_step = -1;
  policy::ExportSummary s;
  if (a.checkpoint) {
    const trainers::CheckpointExport c = trainers::export_checkpoint(a.options);
    s = c.summary;
    checkpoint_step = c.step;
  } else {
    s = policy::export_bundle(a.options);
  }
  // Always prove the bundle loads before reporting success.
  const policy::Bundle b = policy::load_bundle(a.options.out);
  if (a.json) {
    std::cout << nlohmann::json{{"bundle", a.options.out.string()}, {"policy", s.policy}, {"parameters", s.parameters},
                                {"weight_bytes", s.weight_bytes}, {"control_hz", b.control_hz}, {"objects", b.objects},
                                {"checkpoint_step", a.checkpoint ? nlohmann::json(checkpoint_step) : nlohmann::json(nullptr)}}.dump(2)
              << "\n";
  } else {
    std::printf("export %s: %lld parameters (%.2f MB), %zu tracked objects, %.1f Hz -> %s (verified)\n", s.policy.c_str(),
                static_cast<long long>(s.parameters), s.weight_bytes / 1e6, b.objects.size(), b.control_hz,
                a.options.out.string().c_str());
    if (a.checkpoint) std::printf("  weights of the checkpoint at step %lld\n", static_cast<long long>(checkpoint_step));
  }
  return kExitOk;
}

void register_export(CLI::App& root, CommandList& commands) {
  auto a = std::make_shared<ExportArgs>();
  CLI::App* app = root.add_subcommand("export", "Export a trained run as a self-contained bundle for deploy");
  app->add_option("RUN", a->options.run, "Run directory (histpol train --out)")->required();
  app->add_option("--out", a->options.out, "Bundle directory")->required();
  app->add_option("--workspace-margin-m", a->options.workspace_margin_m, "Safety box margin around the demonstrations' TCP range")
      ->capture_default_str();
  app->add_flag("--checkpoint", a->checkpoint,
                "Export the newest checkpoint's weights (EMA for diffusion), e.g. of a run still training");
  app->add_flag("--json", a->json, "Print the summary as JSON");
  commands.push_back({app, [a] { return run_export(*a); }});
}

}  // namespace
HISTPOL_REGISTER_COMMAND(80, register_export);
}  // namespace histpol::cli
