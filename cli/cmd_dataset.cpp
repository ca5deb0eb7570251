// `histpol dataset STORE --out DS`: track datasets for policy training.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli/cli_common.hpp"
#include "libcore/dataset/dataset.hpp"

namespace histpol::cli {
namespace {

struct DatasetArgs {
  dataset::DatasetOptions options;
  bool quiet = false;
  bool json = false;
};

int run_dataset(DatasetArgs& a) {
  a.options.progress = progress_enabled(a.quiet);
  const dataset::DatasetSummary s = dataset::build_dataset(a.options);
  if (a.json) {
    std::cout << nlohmann::json{{"episodes_train", s.episodes_train}, {"episodes_val", s.episodes_val},
                                {"samples_train", s.samples_train}, {"samples_val", s.samples_val},
                                {"frames", s.frames}, {"wrist_camera", a.options.wrist_camera},
                                {"skipped_unsuccessful", s.skipped_unsuccessful}, {"elapsed_s", s.elapsed_s}}.dump(2)
              << "\n";
  } else {
    std::printf("dataset (%s obs%s): %d train / %d val episodes, %lld / %lld samples, %lld frames cached in %.1f s\n",
                a.options.obs.c_str(), a.options.wrist_camera ? " + wrist camera" : "", s.episodes_train, s.episodes_val, static_cast<long long>(s.samples_train),
                static_cast<long long>(s.samples_val), static_cast<long long>(s.frames), s.elapsed_s);
    if (!s.skipped_unsuccessful.empty()) {
      std::printf("left out %zu unsuccessful episode(s):", s.skipped_unsuccessful.size());
      for (const auto& n : s.skipped_unsuccessful) std::printf(" %s", n.c_str());
      std::printf("\n");
    }
  }
  return kExitOk;
}

void register_dataset(CLI::App& root, CommandList& commands) {
  auto a = std::make_shared<DatasetArgs>();
  auto& o = a->options;
  CLI::App* app = root.add_subcommand("dataset", "Build a track dataset (observations, track history, action chunks)");
  app->add_option("STORE", o.store, "Tracked episode store")->required();
  app->add_option("--out", o.out, "Dataset directory")->required();
  app->add_option("--obs", o.obs, "Observation type")->check(CLI::IsMember({"image", "cloud"}))->capture_default_str();
  app->add_option("--image-width", o.image_width, "Cached image width")->capture_default_str();
  app->add_option("--image-height", o.image_height, "Cached image height")->capture_default_str();
  app->add_option("--voxel-m", o.voxel_m, "Cloud voxel size (m)")->capture_default_str();
  app->add_option("--horizon", o.horizon, "Action chunk length H")->check(CLI::Range(1, 1000))->capture_default_str();
  app->add_option("--drop-max", o.drop_max, "Random drop of 0..drop-max recent track frames")->check(CLI::Range(0, 1000))->capture_default_str();
  app->add_option("--val-frac", o.val_frac, "Fraction of episodes held out")->check(CLI::Range(0.0, 0.9))->capture_default_str();
  app->add_option("--seed", o.seed, "Split seed")->capture_default_str();
  app->add_option("--tracks", o.tracks, "Track variant to use (tracks_<variant>.safetensors)")->capture_default_str();
  app->add_option("--camera", o.camera, "Camera (default: the tracked one)");
  app->add_flag("--wrist-camera", o.wrist_camera,
                "Also cache the wrist camera's frames as a second image observation (image datasets; record with sim record --wrist)");
  app->add_option("--fit-workspace", o.fit_workspace_margin_m,
                  "Normalise xyz over the demonstrations' TCP range plus this margin (m) instead of the fixed box")
      ->check(CLI::Range(0.0, 1.0));
  app->add_flag("--successful-only", o.successful_only,
                "Leave out episodes the store marks unsuccessful (a rating below 2, a failed simulated demonstration)");
  app->add_flag("--quiet", a->quiet, "No progress bar");
  app->add_flag("--json", a->json, "Print the summary as JSON");
  commands.push_back({app, [a] { return run_dataset(*a); }});
}

}  // namespace
HISTPOL_REGISTER_COMMAND(60, register_dataset);
}  // namespace histpol::cli
