// The recording loop: per episode, reset -> pre-loaded hand frames -> expert until it stops,
// streaming frames through rise::EpisodeWriter into a staging directory published at the end.
#include "libcore/sim/record.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>

#include "formats/rise/rise_layout.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/sim/ground_truth.hpp"

namespace histpol::sim {
namespace fs = std::filesystem;

namespace {

std::string episode_name(int k) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "episode_%04d", k);
  return buf;
}

SimOptions sim_options(const RecordOptions& o) {
  SimOptions s;
  s.task = o.task;
  s.width = o.width;
  s.height = o.height;
  s.wrist_camera = o.wrist_camera;
  s.depth_noise.enabled = o.depth_noise;
  s.control_hz = o.fps;
  s.slip_probability = o.slip_probability;
  s.T_icam_tcp = rise::default_T_icam_tcp();
  return s;
}

EpisodeSummary record_episode(const RecordOptions& o, int k, const std::string& calib_id) {
  EpisodeSummary es;
  es.name = episode_name(k);
  es.seed = o.seed + static_cast<uint64_t>(k);
  SimEnv env(sim_options(o));
  env.reset(es.seed);
  ExpertOptions eo;
  eo.control_hz = o.fps;
  eo.random_decisions = o.random_decisions;
  eo.handle_grasp_spread_m = o.handle_grasp_spread_m;
  eo.approach_offset_m = o.approach_offset_m;
  eo.regrasp_probability = o.regrasp_probability;
  Expert expert = env.make_expert(eo);

  StagedDirectory staged(o.out / "train" / es.name);
  rise::EpisodeWriter writer(staged.path(), calib_id);
  GroundTruthRecorder gt;
  const int64_t t0 = kEpochMs + static_cast<int64_t>(es.seed % 100000) * 10000000LL + 3600000LL;
  int64_t last_ts = t0, robot_start_ts = -1;
  for (int frame = 0;; ++frame) {
    const int64_t ts = t0 + std::llround(frame * 1000.0 / o.fps);
    const Observation obs = env.observe();
    if (!obs.preload && robot_start_ts < 0) robot_start_ts = ts;
    for (const CameraImage& cam : obs.cameras)
      writer.write_camera_frame(cam.camera.serial, ts, cam.color_bgr, cam.depth_mm);
    // The expert acts on this frame before it is written: the RISE layout keeps the gripper's
    // command beside its measured width (which stops on a held object, short of the command).
    std::optional<Action> action;
    if (!env.done() && !env.in_preload()) action = expert.act(env.world());
    writer.write_lowdim(ts, obs.tcp, obs.gripper_width_m, action ? action->gripper_width_m : obs.gripper_width_m);
    if (o.ground_truth) {
      if (frame == 0) gt.set_first_frame(obs.cameras[0].exact);
      gt.add_frame(env, ts);
    }
    last_ts = ts;
    ++es.frames;
    if (env.done()) break;
    if (env.in_preload()) {
      env.step_preload();
      ++es.preload_frames;
    } else {
      env.step(*action);
    }
  }
  es.result = env.result();
  es.success = es.result.success;
  rise::EpisodeMetadata meta;
  meta.finish_time_ms = last_ts;
  meta.rating = es.success ? 10 : 1;
  meta.task = o.task;
  meta.robot_start_time_ms = robot_start_ts;
  writer.finish(meta);
  staged.commit();
  if (o.ground_truth) {
    StagedDirectory gt_dir(o.out / "ground_truth" / es.name);
    nlohmann::json extra = {{"episode", es.name},
                            {"seed", es.seed},
                            {"fps", o.fps},
                            {"expert_speed_factor", expert.speed_factor()},
                            {"expert_choices", expert.choices()},
                            {"robot_start_time_ms", robot_start_ts}};
    gt.write(gt_dir.path(), env, extra);
    gt_dir.commit();
  }
  return es;
}

}  // namespace

RecordSummary record(const RecordOptions& o) {
  make_task(o.task);  // validates the name before touching the disk
  if (o.episodes < 1) throw Error("--episodes must be at least 1", ErrorContext{{}, {}, "episodes", {}});
  if (o.first_episode < 0)
    throw Error("--first-episode must be 0 or more", ErrorContext{{}, {}, "first-episode", {}});
  // Names are episode_<k> with four digits, so that they sort in recording order.
  if (o.first_episode + static_cast<int64_t>(o.episodes) > 10000)
    throw Error("episodes " + std::to_string(o.first_episode) + " … " +
                    std::to_string(o.first_episode + static_cast<int64_t>(o.episodes) - 1) +
                    " go past episode_9999, the last four-digit name; from --first-episode " +
                    std::to_string(o.first_episode) + ", --episodes can be at most " +
                    std::to_string(std::max(0, 10000 - o.first_episode)),
                ErrorContext{{}, {}, "episodes", {}});
  if (o.fps <= 0) throw Error("--fps must be positive", ErrorContext{{}, {}, "fps", {}});
  if (o.width < 16 || o.height < 16) throw Error("image size too small", ErrorContext{{}, {}, "width", {}});
  const auto start = std::chrono::steady_clock::now();
  RecordSummary summary;
  summary.train_dir = o.out / "train";
  summary.ground_truth_dir = o.out / "ground_truth";
  fs::create_directories(summary.train_dir);
  StagedDirectory::remove_stale(summary.train_dir);
  if (o.ground_truth) {
    fs::create_directories(summary.ground_truth_dir);
    StagedDirectory::remove_stale(summary.ground_truth_dir);
  }

  // One calibration for the whole recording: the global camera's pose plus the in-hand chain.
  const std::string calib_id = std::to_string(kEpochMs + static_cast<int64_t>(o.seed % 100000) * 10000000LL);
  const CameraModel global = default_global_camera(o.width, o.height);
  const CameraModel wrist = default_wrist_camera(o.width, o.height);
  std::map<std::string, Eigen::Matrix3d> K = {{global.serial, global.K()}, {wrist.serial, wrist.K()}};
  std::map<std::string, Eigen::Matrix4d> T_base_cam = {{global.serial, global.T_base_cam.matrix()}};
  const rise::Calibration calib = rise::make_calibration(calib_id, K, T_base_cam, to_pose7(ready_tcp_pose()),
                                                         wrist.serial, rise::default_T_icam_tcp());
  rise::write_calibration(o.out, calib);
  summary.calib_dir = o.out / "calib" / calib_id;

  summary.episodes.resize(static_cast<size_t>(o.episodes));
  // Twice the cores by default: the per-file fsyncs of the writer block without using a core.
  const int auto_threads = 2 * static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int threads = std::max(1, std::min(o.episodes, o.threads > 0 ? o.threads : auto_threads));
  std::atomic<int> next{0};
  std::mutex mutex;
  std::exception_ptr failure;
  auto worker = [&] {
    for (int k; (k = next.fetch_add(1)) < o.episodes;) {
      try {
        summary.episodes[static_cast<size_t>(k)] = record_episode(o, o.first_episode + k, calib_id);
        if (o.on_episode_done) {
          std::lock_guard<std::mutex> lock(mutex);
          o.on_episode_done(o.first_episode + k);
        }
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!failure) failure = std::current_exception();
        next = o.episodes;  // stop the other workers early
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);

  std::vector<TrialResult> results;
  for (const auto& e : summary.episodes) {
    summary.frames += e.frames;
    results.push_back(e.result);
  }
  summary.metrics = compute_metrics(results);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace histpol::sim
