// The tiny dataset behind the trainer tests.
#include "tests/trainers/train_fixture.hpp"

#include "libcore/dataset/dataset.hpp"
#include "libcore/perception/track_stage.hpp"
#include "libcore/policy/bundle.hpp"
#include "trainers/src/train.hpp"
#include "tests/formats/ingest/rise_fixture.hpp"
#include "tests/support/tracked_store.hpp"

namespace histpol::test {
namespace fs = std::filesystem;

const fs::path& tiny_dataset() {
  static const fs::path dir = [] {
    const fs::path root = scratch_dir("trainers");
    RiseFixture fx;
    fx.frames = 30;
    fx.write_calibration(root / "src");
    for (const char* name : {"ep_a", "ep_b", "ep_c"}) fx.write_episode(root / "src", name, fx.timestamp(6));
    perception::TrackStageOptions to;
    to.tracker.kind = perception::TrackerKind::kEndEffector;
    to.variant = "ee";
    ingest_and_track(root / "src", root / "store", to);
    dataset::DatasetOptions d;
    d.store = root / "store";
    d.out = root / "ds";
    d.tracks = "ee";
    d.horizon = 4;
    d.drop_max = 3;
    d.val_frac = 0.34;
    d.image_width = 32;
    d.image_height = 24;
    d.progress = false;
    dataset::build_dataset(d);
    return root / "ds";
  }();
  return dir;
}

TinyExport train_and_export_tiny(const std::string& name, const nlohmann::json& policy_extra, int steps) {
  trainers::TrainOptions o;
  o.dataset = tiny_dataset();
  o.out = scratch_path(name + "_run");
  o.policy = "hist-act";
  o.progress = false;
  o.policy_overrides = tiny_policy();
  o.policy_overrides.merge_patch(policy_extra);
  o.train.steps = steps;
  o.train.batch_size = 4;
  o.train.threads = 1;
  trainers::run_training(o);
  TinyExport out{o.out, scratch_path(name + "_bundle")};
  policy::export_bundle({o.out, out.bundle});
  return out;
}

const TinyExport& tiny_export() {
  static const TinyExport e = train_and_export_tiny("export");
  return e;
}

nlohmann::json tiny_policy() {
  return {{"d_model", 16}, {"heads", 2}, {"encoder_layers", 1}, {"decoder_layers", 1}, {"ffn", 32}, {"dropout", 0.1},
          {"cnn_channels", {8, 16}}, {"track", {{"dim", 8}, {"heads", 2}, {"ffn", 16}}}};
}

}  // namespace histpol::test
