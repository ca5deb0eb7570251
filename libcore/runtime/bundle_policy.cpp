// Adapting a loaded bundle to the runtime's ChunkPolicy contract.
#include "libcore/runtime/bundle_policy.hpp"

#include "libcore/policy/batch.hpp"
#include "libcore/policy/bundle.hpp"
#include "libcore/policy/track_stream.hpp"

namespace histpol::runtime {
namespace {

class BundlePolicy : public ChunkPolicy {
 public:
  explicit BundlePolicy(policy::Bundle bundle) : bundle_(std::move(bundle)) {
    const policy::PolicyConfig& c = bundle_.config;
    spec_.policy = c.policy;
    spec_.obs = c.obs;
    spec_.image_width = c.image_width;
    spec_.image_height = c.image_height;
    spec_.voxel_m = bundle_.voxel_m;
    spec_.cloud_stride_px = bundle_.cloud_stride_px;
    spec_.horizon = c.horizon;
    spec_.control_hz = bundle_.control_hz;
    spec_.uses_tracks = c.uses_tracks();
    spec_.objects = bundle_.objects;
    spec_.points_per_object = bundle_.sampling.points_per_object;
    spec_.camera_serial = bundle_.camera.serial;
    spec_.camera_width = bundle_.camera.width;
    spec_.camera_height = bundle_.camera.height;
    spec_.wrist_camera_serial = bundle_.wrist_camera.serial;
    spec_.tracker = bundle_.tracker;
    spec_.sampling = bundle_.sampling;
    spec_.normalization = bundle_.normalization;
    spec_.demo_robot_s_max = bundle_.demo_robot_s_max;
    spec_.oracle_tracks = bundle_.oracle_tracks;
    spec_.lag_fill = c.track.lag_fill;
    if (c.act_latent_dim > 0) spec_.act_latent = c.act_latent_inference;
    // The bundle's box (the demonstrations' TCP range plus a margin), never wider than the
    // runtime's default safe workspace.
    spec_.safety.workspace_min = bundle_.workspace_min.cwiseMax(spec_.safety.workspace_min);
    spec_.safety.workspace_max = bundle_.workspace_max.cwiseMin(spec_.safety.workspace_max);
    // Full-history policies stream their tracks: per-query cost independent of history length.
    if (const policy::TrackEncoder* encoder = bundle_.model->track_encoder(); encoder && c.track.history_window == 0)
      stream_ = std::make_unique<policy::TrackEncoderStream>(*encoder);
  }

  const PolicySpec& spec() const override { return spec_; }
  void reset(uint64_t seed) override {
    seed_ = seed;
    calls_ = 0;
    if (stream_) stream_->reset();
  }

  std::vector<float> predict(const dataset::Sample& input) override {
    policy::Batch batch = policy::collate({input}, bundle_.config, false, stream_ == nullptr);
    batch.episode_seed = seed_;
    if (stream_) {
      // With "hold" the frames after input.history are held copies, final only once tracked.
      const float* tracks = policy::seen_tracks(input, bundle_.config, held_);
      batch.track_tokens = stream_->encode(tracks, static_cast<int64_t>(input.num_objects) * input.points_per_object,
                                           policy::seen_frames(input, bundle_.config), input.history);
    }
    // Each query of a trial draws its own (reproducible) diffusion noise.
    const ag::Tensor actions = bundle_.model->predict(batch, seed_ * 1000003ull + calls_++);
    const float* a = actions.data<float>();
    return std::vector<float>(a, a + actions.numel());
  }

 private:
  policy::Bundle bundle_;
  PolicySpec spec_;
  std::unique_ptr<policy::TrackEncoderStream> stream_;
  std::vector<float> held_;  // the held history of the current query ("hold")
  uint64_t seed_ = 0, calls_ = 0;
};

}  // namespace

std::unique_ptr<ChunkPolicy> load_bundle_policy(const std::filesystem::path& dir, const std::string& lag_fill,
                                                const std::string& act_latent) {
  policy::Bundle bundle = policy::load_bundle(dir);
  policy::override_lag_fill(bundle, lag_fill, "--lag-fill");
  policy::override_act_latent(bundle, act_latent, "--act-latent");
  return std::make_unique<BundlePolicy>(std::move(bundle));
}

}  // namespace histpol::runtime
