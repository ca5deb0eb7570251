// The control step: tracker feed, policy query, ensembling, safety.
#include "libcore/runtime/deploy_runtime.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "libcore/base/error.hpp"
#include "libcore/dataset/observation.hpp"
#include "libcore/dataset/rotation6d.hpp"
#include "libcore/perception/point_sampling.hpp"
#include "libcore/sim/ground_truth.hpp"

namespace histpol::runtime {
using Clock = std::chrono::steady_clock;

namespace {

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

Command measured_command(const sim::Observation& obs) {
  const Eigen::Matrix4d T = pose7_to_matrix(obs.tcp);
  return {T.topRightCorner<3, 1>(), T.topLeftCorner<3, 3>(), obs.gripper_width_m};
}

sim::Action to_action(const Command& c) {
  sim::Action a;
  a.tcp = sim::make_pose(c.position_m, c.rotation);
  a.gripper_width_m = c.gripper_width_m;
  return a;
}

Command to_command(const Action10& a) {
  const Eigen::Matrix<double, 6, 1> r6 = a.segment<6>(3);
  return {a.head<3>(), dataset::rotation_from_6d(r6), a[9]};
}

}  // namespace

RuntimeStats& RuntimeStats::operator+=(const RuntimeStats& o) {
  steps += o.steps;
  preload_frames += o.preload_frames;
  queries += o.queries;
  rejected_chunks += o.rejected_chunks;
  starved_steps += o.starved_steps;
  predict_s += o.predict_s;
  act_s += o.act_s;
  lag_samples += o.lag_samples;
  lag_sum += o.lag_sum;
  lag_max = std::max(lag_max, o.lag_max);
  tracker.frames += o.tracker.frames;
  tracker.missing_frames += o.tracker.missing_frames;
  tracker.tracker_s += o.tracker.tracker_s;
  tracker.wait_s += o.tracker.wait_s;
  safety += o.safety;
  return *this;
}

DeployRuntime::DeployRuntime(ChunkPolicy& policy, RuntimeOptions options)
    : policy_(policy),
      spec_(policy.spec()),
      options_(options),
      safety_options_(options.safety.value_or(policy.spec().safety)),
      ensemble_(options.ensemble),
      safety_(safety_options_),
      watchdog_(safety_options_.watchdog_timeout_s) {
  if (options_.inference_every < 1 || options_.inference_every > spec_.horizon)
    throw Error("inference_every must be between 1 and the policy's horizon (" + std::to_string(spec_.horizon) + ")",
                ErrorContext{"", {}, "inference_every", "lower --inference-every"});
  if (spec_.obs != "image" && spec_.obs != "cloud")
    throw Error("policy observation must be image or cloud, not '" + spec_.obs + "'", ErrorContext{"", {}, "obs", {}});
}

DeployRuntime::~DeployRuntime() = default;

void DeployRuntime::reset(uint64_t seed, sim::SimEnv& env) {
  tracker_.reset();
  oracle_.reset();
  first_tracked_frame_ = -1;
  ensemble_.clear();
  safety_ = SafetyFilter(safety_options_);
  watchdog_ = Watchdog(safety_options_.watchdog_timeout_s);
  step_ = 0;
  stats_ = {};
  env_ = &env;
  // The tracked objects must exist in this task (checked before anything runs).
  const sim::World& world = env.world();
  const bool by_mask = spec_.uses_tracks && spec_.tracker.kind != perception::TrackerKind::kEndEffector;
  for (const std::string& name : by_mask ? spec_.objects : std::vector<std::string>{}) {
    bool found = false;
    for (int i = 0; i < world.num_objects(); ++i) found = found || world.object(i).spec.name == name;
    if (!found)
      throw Error("the policy tracks object '" + name + "', which task '" + env.options().task + "' does not have",
                  ErrorContext{"", {}, "objects", "deploy on the task the policy was trained on"});
  }
  policy_.reset(seed);
  if (auto* attached = dynamic_cast<SimAttachedPolicy*>(&policy_)) attached->attach(env);
}

const sim::CameraImage& DeployRuntime::camera(const sim::Observation& obs, const std::string& serial) const {
  if (serial.empty()) return obs.cameras.front();
  for (const sim::CameraImage& c : obs.cameras)
    if (c.camera.serial == serial) return c;
  throw Error("no camera '" + serial + "' in the observation", ErrorContext{"", obs.frame, "camera", {}});
}

const sim::CameraImage& DeployRuntime::camera(const sim::Observation& obs) const { return camera(obs, spec_.camera_serial); }

void DeployRuntime::feed_tracker(const sim::Observation& obs) {
  if (!spec_.uses_tracks) return;
  const bool fresh = !obs.cameras.empty();
  if (!tracker_ && !oracle_) {
    if (!fresh) return;  // the trial's first frame has not arrived yet
    const sim::CameraImage& cam = camera(obs);
    const auto pinhole = geometry::PinholeCamera::from_K(cam.camera.K(), cam.camera.width, cam.camera.height);
    std::vector<perception::TrackQuery> queries;
    if (spec_.tracker.kind != perception::TrackerKind::kEndEffector) {
      // The simulator's ground-truth segmentation stands in for the paper's SAM-2 clicks: the
      // masks `sim record` writes as masks/<object>.png, taken from this frame.
      if (&cam != &obs.cameras.front())
        throw Error("objects are selected in the global camera; the policy's camera is '" + cam.camera.serial + "'",
                    ErrorContext{"", obs.frame, "camera", "track in the global camera (750612070851)"});
      const auto masks = sim::ground_truth_masks(obs, *env_);
      perception::SamplingOptions sampling = spec_.sampling;  // as run_track_stage: method, seed, erosion
      sampling.points_per_object = spec_.points_per_object;
      for (const std::string& name : spec_.objects) {
        const auto it = std::find_if(masks.begin(), masks.end(), [&](const auto& m) { return m.first == name; });
        const cv::Mat& mask = it->second;  // present: checked in reset()
        if (cv::countNonZero(mask) == 0)
          throw Error("object '" + name + "' is not visible on the first tracked frame",
                      ErrorContext{"", obs.frame, "objects",
                                   options_.preload ? "" : "objects hidden at the robot's start are selected on the first pre-loaded frame: use --preload"});
        queries.push_back({name, mask, perception::sample_points(mask, cam.depth_mm, sampling, name)});
      }
    }
    if (spec_.oracle_tracks) {
      if (spec_.tracker.kind == perception::TrackerKind::kEndEffector)
        throw Error("oracle tracks follow objects, not the end effector", ErrorContext{"", obs.frame, "tracker", {}});
      oracle_ = std::make_unique<OracleTracks>(options_.tracking);
      oracle_->start(*env_, queries);
    } else {
      tracker_ = std::make_unique<TrackRunner>(options_.tracking, spec_.tracker, pinhole, 1000.0);  // sim depth: mm
      tracker_->start(cam.color_bgr, cam.depth_mm, cam.camera.T_base_cam.matrix(), obs.tcp, std::move(queries));
    }
    first_tracked_frame_ = obs.frame;
    return;
  }
  if (oracle_) {
    fresh ? oracle_->push(*env_) : oracle_->push_missing();
    return;
  }
  if (!fresh) {
    tracker_->push_missing();
    return;
  }
  const sim::CameraImage& cam = camera(obs);
  tracker_->push(cam.color_bgr, cam.depth_mm, cam.camera.T_base_cam.matrix(), obs.tcp);
}

void DeployRuntime::observe_preload(const sim::Observation& obs) {
  ++stats_.preload_frames;
  if (!options_.preload) return;
  const auto t0 = Clock::now();
  if (!obs.cameras.empty()) watchdog_.feed(obs.frame / spec_.control_hz);
  feed_tracker(obs);
  stats_.act_s += seconds_since(t0);
}

void DeployRuntime::query(const sim::Observation& obs) {
  const sim::CameraImage& cam = camera(obs);
  const dataset::Normalization& norm = spec_.normalization;
  dataset::Sample s;
  s.episode = "deploy";
  s.frame = obs.frame;
  if (spec_.obs == "image") {
    s.image = dataset::image_observation(cam.color_bgr, spec_.image_width, spec_.image_height);
    if (!spec_.wrist_camera_serial.empty())
      s.wrist_image = dataset::image_observation(camera(obs, spec_.wrist_camera_serial).color_bgr, spec_.image_width, spec_.image_height);
  } else {
    const auto pinhole = geometry::PinholeCamera::from_K(cam.camera.K(), cam.camera.width, cam.camera.height);
    s.cloud = dataset::cloud_observation(cam.color_bgr, cam.depth_mm, pinhole, 1000.0, cam.camera.T_base_cam.matrix(), norm,
                                         spec_.voxel_m, spec_.cloud_stride_px);
  }
  auto proprio = dataset::pose_to_action(pose7_to_matrix(obs.tcp), obs.gripper_width_m);
  norm.normalize_action(proprio.data());
  for (int k = 0; k < dataset::kActionDim; ++k) s.proprio.push_back(static_cast<float>(proprio[k]));
  if (tracker_ || oracle_) {
    // The track history of frames [0, t) as training saw it, minus what the tracker has not
    // published yet (async): exactly the frames random drop removes in training.
    const int64_t t = obs.frame - first_tracked_frame_;
    TrackHistory h = oracle_ ? oracle_->history(t) : tracker_->history(t);
    const dataset::TrackHistoryView view{h.points.data(), h.visible.data(), h.num_objects, h.points_per_object, h.frames};
    dataset::TrackFeatures f = dataset::track_features(view, h.frames, norm);
    s.num_objects = h.num_objects;
    s.points_per_object = h.points_per_object;
    s.history = static_cast<int>(h.frames);
    const int64_t lag = std::max<int64_t>(0, t - h.frames);
    s.drop = static_cast<int>(lag);
    s.tracks = std::move(f.displacement);
    s.track_visible = std::move(f.visible);
    s.track_position = std::move(f.last_position);
    ++stats_.lag_samples;
    stats_.lag_sum += static_cast<double>(lag);
    stats_.lag_max = std::max(stats_.lag_max, lag);
  }
  const auto t0 = Clock::now();
  const std::vector<float> out = policy_.predict(s);
  stats_.predict_s += seconds_since(t0);
  ++stats_.queries;
  const size_t H = static_cast<size_t>(spec_.horizon);
  if (out.size() != H * dataset::kActionDim)
    throw Error("the policy returned " + std::to_string(out.size()) + " values, expected horizon x 10 = " +
                    std::to_string(H * dataset::kActionDim),
                ErrorContext{"", obs.frame, "predict", {}});
  std::vector<Action10> chunk(H);
  bool finite = true;
  for (size_t h = 0; h < H; ++h) {
    for (int k = 0; k < dataset::kActionDim; ++k) chunk[h][k] = out[h * dataset::kActionDim + static_cast<size_t>(k)];
    norm.denormalize_action(chunk[h].data());
    finite = finite && chunk[h].allFinite();
  }
  if (!finite) {
    ++stats_.rejected_chunks;  // the older chunks (and the safety filter's hold) cover these steps
    return;
  }
  ensemble_.add(step_, std::move(chunk));
}

sim::Action DeployRuntime::act(const sim::Observation& obs) {
  const auto t0 = Clock::now();
  const double now_s = obs.frame / spec_.control_hz;
  const bool fresh = !obs.cameras.empty();
  if (step_ == 0) safety_.reset(measured_command(obs));
  if (fresh) watchdog_.feed(now_s);
  feed_tracker(obs);
  Command command;
  if (watchdog_.expired(now_s)) {
    command = safety_.hold();
  } else {
    if (fresh && step_ % options_.inference_every == 0) query(obs);
    const std::optional<Action10> a = ensemble_.at(step_);
    if (a) {
      command = safety_.apply(to_command(*a));
    } else {
      ++stats_.starved_steps;
      command = safety_.last();
    }
  }
  ++step_;
  ++stats_.steps;
  stats_.safety = safety_.counters();
  stats_.act_s += seconds_since(t0);
  return to_action(command);
}

RuntimeStats DeployRuntime::finish_trial() {
  if (tracker_) {
    tracker_->drain();
    stats_.tracker = tracker_->stats();
  }
  if (oracle_) stats_.tracker = oracle_->stats();
  stats_.safety = safety_.counters();
  return stats_;
}

TrackHistory DeployRuntime::tracks() {
  if (oracle_) return oracle_->all();
  return tracker_ ? tracker_->drain() : TrackHistory{};
}

}  // namespace histpol::runtime
