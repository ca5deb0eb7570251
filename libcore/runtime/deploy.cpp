// The deploy stage: one sim::evaluate per trial through the runtime, optional recording.
#include "libcore/runtime/deploy.hpp"

#include <chrono>
#include <cmath>

#include "formats/store/store.hpp"
#include "libcore/base/error.hpp"
#include "libcore/base/progress.hpp"
#include "libcore/sim/renderer.hpp"
#include "libcore/sim/task.hpp"

namespace histpol::runtime {
namespace fs = std::filesystem;

namespace {

constexpr int64_t kEpochMs = 1700000000000;

store::CameraInfo camera_info(const sim::CameraModel& c, double fps) {
  store::CameraInfo info;
  info.serial = c.serial;
  info.width = c.width;
  info.height = c.height;
  info.K = c.K();
  info.depth_scale = 1000.0;
  info.fps = fps;
  if (c.serial == sim::default_wrist_camera().serial) {
    info.wrist = true;
    info.T_tcp_cam = rigid_inverse(sim::default_T_icam_tcp());
  } else {
    info.T_base_cam = c.T_base_cam.matrix();
  }
  return info;
}

// Writes what the runtime observed (every pre-loaded and robot frame) as a store episode.
class RecordingPolicy : public sim::Policy {
 public:
  RecordingPolicy(sim::Policy& inner, fs::path root, double fps) : inner_(inner), root_(std::move(root)), fps_(fps) {}
  void reset(uint64_t seed, sim::SimEnv& env) override {
    seed_ = seed;
    writer_.reset();
    timestamps_.clear(), tcp_.clear(), width_.clear(), command_.clear(), cameras_.clear();
    preload_frames_ = 0;
    inner_.reset(seed, env);
  }
  void observe_preload(const sim::Observation& obs) override {
    write(obs);
    command_.push_back(obs.gripper_width_m);  // the robot waits: its gripper holds its width
    ++preload_frames_;
    inner_.observe_preload(obs);
  }
  sim::Action act(const sim::Observation& obs) override {
    write(obs);
    const sim::Action action = inner_.act(obs);
    command_.push_back(action.gripper_width_m);
    return action;
  }
  void commit(const std::string& task, const sim::TrialResult& result) {
    if (!writer_) return;
    store::EpisodeMeta meta;
    meta.name = name();
    meta.task = task;
    meta.success = result.success;
    meta.rating = result.success ? 10 : 1;
    meta.finish_time_ms = timestamps_.empty() ? 0 : timestamps_.back();
    meta.robot_start_index = preload_frames_;
    meta.source = "histpol deploy (seed " + std::to_string(seed_) + ")";
    meta.calib_id = "sim";
    meta.cameras = cameras_;
    std::map<std::string, std::vector<int64_t>> camera_ts;
    for (const auto& c : cameras_) camera_ts[c.serial] = timestamps_;
    writer_->commit(meta, timestamps_, tcp_, width_, {}, camera_ts, command_);
    writer_.reset();
  }

 private:
  std::string name() const { return "rollout_" + std::to_string(seed_); }
  void write(const sim::Observation& obs) {
    if (!writer_) {
      for (const auto& c : obs.cameras) cameras_.push_back(camera_info(c.camera, fps_));
      store::Manifest manifest;  // before the writer: ensure_store clears stale staging directories
      manifest.robot = "sim";
      manifest.source_format = "sim-deploy";
      manifest.cameras = cameras_;
      store::ensure_store(root_, manifest);
      std::vector<std::string> serials;
      for (const auto& c : cameras_) serials.push_back(c.serial);
      writer_ = std::make_unique<store::EpisodeWriter>(root_, name(), serials);
    }
    const int64_t i = static_cast<int64_t>(timestamps_.size());
    const int64_t t0 = kEpochMs + static_cast<int64_t>(seed_ % 100000) * 10000000LL + 3600000LL;
    timestamps_.push_back(t0 + std::llround(i * 1000.0 / fps_));
    tcp_.push_back(obs.tcp);
    width_.push_back(obs.gripper_width_m);
    for (const auto& c : obs.cameras) {
      writer_->write_color(c.camera.serial, i, c.color_bgr);
      writer_->write_depth(c.camera.serial, i, c.depth_mm);
    }
  }

  sim::Policy& inner_;
  fs::path root_;
  double fps_;
  uint64_t seed_ = 0;
  std::unique_ptr<store::EpisodeWriter> writer_;
  std::vector<int64_t> timestamps_;
  std::vector<Pose7> tcp_;
  std::vector<double> width_, command_;  // measured and commanded gripper widths
  std::vector<store::CameraInfo> cameras_;
  int64_t preload_frames_ = 0;
};

}  // namespace

double trial_time_limit_s(double max_episode_s, const PolicySpec& spec) {
  if (max_episode_s > 0) return max_episode_s;
  if (spec.demo_robot_s_max > 0) return std::max(10.0, 2.0 * spec.demo_robot_s_max);
  return 150.0;
}

DeployReport run_deploy(const DeployOptions& o, ChunkPolicy& policy) {
  sim::make_task(o.task);  // validates the name
  if (o.trials < 1) throw Error("--trials must be at least 1", ErrorContext{"", {}, "trials", {}});
  const auto start = std::chrono::steady_clock::now();
  const PolicySpec& spec = policy.spec();
  sim::EvaluateOptions eo;
  eo.sim.task = o.task;
  eo.sim.width = spec.camera_width;
  eo.sim.height = spec.camera_height;
  eo.sim.control_hz = spec.control_hz;
  const std::string sim_wrist = sim::default_wrist_camera().serial;
  if (!spec.wrist_camera_serial.empty() && spec.wrist_camera_serial != sim_wrist)
    throw Error("the policy reads wrist camera '" + spec.wrist_camera_serial + "', but the simulator's wrist camera is " + sim_wrist,
                ErrorContext{"", {}, "wrist_camera", "train on demonstrations recorded with histpol sim record --wrist"});
  eo.sim.wrist_camera = spec.camera_serial == sim_wrist || !spec.wrist_camera_serial.empty();
  eo.sim.max_episode_s = trial_time_limit_s(o.max_episode_s, spec);
  if (o.max_episode_s < 0) throw Error("--max-episode-s must be >= 0", ErrorContext{"", {}, "max_episode_s", "0 derives it from the demonstrations"});
  eo.sim.idle_stop_s = o.idle_stop_s;
  if (o.grasp_assist_m < 0) throw Error("--grasp-assist-mm must be >= 0", ErrorContext{"", {}, "grasp_assist_m", "0 is the real grasp"});
  eo.sim.grasp_assist_m = o.grasp_assist_m;
  if (o.slip_probability < 0 || o.slip_probability > 1)
    throw Error("--slip-probability must be in [0, 1]", ErrorContext{"", {}, "slip_probability", "0 is no slip"});
  eo.sim.slip_probability = o.slip_probability;
  eo.sim.depth_noise.enabled = o.depth_noise;

  DeployRuntime runtime(policy, o.runtime);
  std::unique_ptr<RecordingPolicy> recorder;
  if (!o.record.empty()) recorder = std::make_unique<RecordingPolicy>(runtime, o.record, spec.control_hz);
  sim::Policy& driven = recorder ? static_cast<sim::Policy&>(*recorder) : runtime;

  DeployReport r;
  r.label = o.label;
  r.policy = spec.policy;
  r.bundle = o.bundle;
  r.task = o.task;
  r.tracking = tracking_mode_name(o.runtime.tracking.mode);
  r.track_step = o.runtime.tracking.track_step;
  r.latency_frames = o.runtime.tracking.latency_frames;
  r.lag_fill = spec.lag_fill;
  r.act_latent = spec.act_latent;
  r.inference_every = o.runtime.inference_every;
  r.ensemble = ensemble_mode_name(o.runtime.ensemble.mode);
  r.preload = o.runtime.preload;
  r.seed = o.seed;
  r.max_episode_s = eo.sim.max_episode_s;
  r.grasp_assist_m = o.grasp_assist_m;
  r.slip_probability = o.slip_probability;
  r.depth_noise = o.depth_noise;
  ProgressBar bar("deploy " + o.task, o.trials, "trials", o.progress);
  std::vector<sim::TrialResult> results;
  RuntimeStats total;
  for (int k = 0; k < o.trials; ++k) {
    eo.seeds = {o.seed + static_cast<uint64_t>(k)};
    const sim::EvaluateSummary s = sim::evaluate(eo, driven);
    const RuntimeStats st = runtime.finish_trial();
    const sim::TrialResult& result = s.trials.at(0);
    if (recorder) recorder->commit(o.task, result);
    TrialReport t;
    t.seed = eo.seeds[0];
    t.success = result.success;
    t.num_decisions = result.num_decisions;
    t.decisions = result.decisions;
    t.grasp_attempts = result.grasp_attempts;
    t.pours = result.pours;
    t.placements = result.placements;
    t.dips = result.dips;
    t.timed_out = result.timed_out;
    t.objects_at_start = result.objects_at_start;
    t.frames = static_cast<int>(s.frames);
    t.preload_frames = static_cast<int>(st.preload_frames);
    t.queries = st.queries;
    t.lag_mean = st.lag_mean();
    t.lag_max = st.lag_max;
    t.safety = st.safety;
    r.trials.push_back(t);
    results.push_back(result);
    total += st;
    r.frames += s.frames;
    bar.add(1);
    bar.set_status("SR " + std::to_string(static_cast<int>(std::lround(100.0 * sim::compute_metrics(results).sr))) + "%");
    if (o.on_trial_done) o.on_trial_done(k, t);
  }
  bar.finish();
  r.metrics = sim::compute_metrics(results);
  r.policy_hz = total.predict_s > 0 ? total.queries / total.predict_s : 0;
  r.tracker_hz = total.tracker.hz();
  r.runtime_hz = total.act_s > 0 ? total.steps / total.act_s : 0;
  r.lag_mean = total.lag_mean();
  r.lag_max = total.lag_max;
  r.queries = total.queries;
  r.steps = total.steps;
  r.rejected_chunks = total.rejected_chunks;
  r.starved_steps = total.starved_steps;
  r.missing_frames = total.tracker.missing_frames;
  r.safety = total.safety;
  r.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

}  // namespace histpol::runtime
