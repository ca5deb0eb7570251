// Drives the tracker over a store: object selection, sampling, tracking, writing, rendering.
#include "libcore/perception/track_stage.hpp"

#include <atomic>
#include <condition_variable>
#include <deque>
#include <chrono>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "formats/store/store.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/base/progress.hpp"
#include "libcore/perception/track_file.hpp"

namespace histpol::perception {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

nlohmann::json tracker_config_json(const TrackStageOptions& o) {
  const TrackerOptions& t = o.tracker;
  nlohmann::json j = {
      {"tracker", tracker_name(t.kind)},
      {"objects", o.objects == ObjectSource::kPrompts ? "prompts" : o.objects == ObjectSource::kAuto ? "auto" : "ground_truth"},
      {"prompts", o.prompts.empty() ? "" : fs::absolute(o.prompts).string()},
      {"points_per_object", o.sampling.points_per_object},
      {"sampling", o.sampling.method == SamplingOptions::Method::kRandom ? "random" : "farthest"},
      {"erode_px", o.sampling.erode_px},
      {"seed", o.sampling.seed},
      {"support_points", t.support_points},
      {"lk_window_px", t.lk_window_px},
      {"lk_levels", t.lk_levels},
      {"fb_max_px", t.fb_max_px},
      {"inlier_m", t.inlier_m},
      {"visibility_depth_m", t.visibility_depth_m},
      {"min_inliers", t.min_inliers},
      {"ransac_iterations", t.ransac_iterations},
      {"max_step_m", t.max_step_m},
      {"velocity_damping", t.velocity_damping},
      {"keyframe_anchoring", t.keyframe_anchoring},
      {"redetect_every", t.redetect_every},
      {"redetect_min_inliers", t.redetect_min_inliers},
      {"gripper_hypothesis", t.gripper_hypothesis},
      {"depth_icp", t.depth_icp},
      {"surface_points", t.surface_points},
      {"icp_iterations", t.icp_iterations},
      {"depth_min_support", t.depth_min_support},
      {"depth_min_fraction", t.depth_min_fraction},
      {"departure_m", t.departure_m},
      {"twin_redetect_radius_m", t.twin_redetect_radius_m},
      {"occluder_hypothesis", t.occluder_hypothesis},
      {"carry_over_still_fit", t.carry_over_still_fit},
      {"support_prior", t.support_prior},
      {"max_fall_m", t.max_fall_m},
      {"gripper_reach_m", t.gripper_reach_m},
      {"gripper_active_frames", t.gripper_active_frames},
      {"upright_prior", t.upright_prior},
      {"settle_reseeds", t.settle_reseeds},
      {"seat_on_base", t.seat_on_base},
      {"contact_motion", t.contact_motion},
      {"contact_m", t.contact_m},
      {"color_redetect", t.color_redetect},
      {"containment_volume", t.containment_volume},
      {"depth_search", t.depth_search},
      {"depth_search_m", t.depth_search_m},
      {"loss", t.fit.loss == RigidFitOptions::Loss::kHuber ? "huber" : "cauchy"},
      {"loss_scale_m", t.fit.loss_scale_m},
      {"camera", o.camera},
  };
  return j;
}

fs::path ground_truth_dir_for(const fs::path& gt_root, const std::string& source, const std::string& episode) {
  if (!gt_root.empty()) return gt_root / episode;
  // sim record writes OUT/train/<episode> and OUT/ground_truth/<episode>.
  return fs::path(source).parent_path().parent_path() / "ground_truth" / episode;
}

namespace {

std::string hash_hex(const std::string& s) {
  uint64_t h = 1469598103934665603ull;  // FNV-1a: stable across runs and builds
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string pick_camera(const store::Episode& ep, const std::string& wanted) {
  if (!wanted.empty()) return ep.camera(wanted).serial;
  for (const auto& c : ep.meta().cameras)
    if (!c.wrist) return c.serial;
  throw Error("episode has no fixed camera to track with", ErrorContext{ep.dir().string(), {}, "camera", "pass --camera"});
}

cv::Scalar object_color(size_t i) {
  static const cv::Scalar palette[] = {{60, 180, 255}, {80, 220, 80}, {255, 120, 60}, {200, 80, 220}, {40, 220, 220}, {220, 200, 40}};
  return palette[i % 6];
}

// A strip of 6 frames with each point's recent trail; invisible points are hollow.
void render_strip(const store::Episode& ep, const std::string& serial, const TrackSet& t, const fs::path& out) {
  const int columns = std::min(6, t.frames);
  const store::CameraInfo& cam = ep.camera(serial);
  const geometry::PinholeCamera pin = geometry::PinholeCamera::from_K(cam.K, cam.width, cam.height);
  const int tw = 320, th = tw * cam.height / cam.width;
  cv::Mat strip(th, tw * columns, CV_8UC3);
  for (int c = 0; c < columns; ++c) {
    const int frame = columns == 1 ? 0 : c * (t.frames - 1) / (columns - 1);
    cv::Mat img = ep.color(serial, frame);
    const double s = static_cast<double>(tw) / cam.width;
    cv::resize(img, img, {tw, th});
    for (int n = 0; n < t.num_objects(); ++n)
      for (int k = 0; k < t.points_per_object; ++k) {
        std::vector<cv::Point> trail;
        for (int f = std::max(0, frame - 30); f <= frame; ++f) {
          const size_t i = t.index(n, k, f) * 3;
          const Eigen::Vector3d Xc(t.points_cam[i], t.points_cam[i + 1], t.points_cam[i + 2]);
          if (Xc.z() <= 0) continue;
          const Eigen::Vector2d uv = pin.project(Xc) * s;
          trail.emplace_back(static_cast<int>(uv.x()), static_cast<int>(uv.y()));
        }
        if (trail.empty()) continue;
        cv::polylines(img, trail, false, object_color(static_cast<size_t>(n)), 1, cv::LINE_AA);
        const bool vis = t.visible[t.index(n, k, frame)];
        cv::circle(img, trail.back(), 3, object_color(static_cast<size_t>(n)), vis ? cv::FILLED : 1, cv::LINE_AA);
      }
    char label[64];
    std::snprintf(label, sizeof label, "#%d%s", frame, frame < t.robot_start_index ? " (pre-loaded)" : "");
    cv::putText(img, label, {5, 16}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    img.copyTo(strip(cv::Rect(c * tw, 0, tw, th)));
  }
  for (int n = 0; n < t.num_objects(); ++n)
    cv::putText(strip, t.objects[static_cast<size_t>(n)], {5 + 110 * n, th - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                object_color(static_cast<size_t>(n)), 1, cv::LINE_AA);
  std::vector<uint8_t> png;
  cv::imencode(".png", strip, png);
  write_file_atomic(out, std::span<const uint8_t>(png));
}

// Decodes frames 1..T-1 on its own thread, at most kDepth frames ahead of the consumer.
class FramePrefetcher {
 public:
  FramePrefetcher(const store::Episode& ep, const std::string& serial, int64_t frames)
      : thread_([this, &ep, serial, frames] {
          for (int64_t i = 1; i < frames; ++i) {
            Item item;
            try {
              item.color = ep.color(serial, i);
              item.depth = ep.depth(serial, i);
            } catch (...) {
              item.error = std::current_exception();
            }
            std::unique_lock lock(mutex_);
            space_.wait(lock, [&] { return queue_.size() < kDepth || stop_; });
            if (stop_) return;
            queue_.push_back(std::move(item));
            ready_.notify_one();
          }
        }) {}
  ~FramePrefetcher() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    space_.notify_all();
    thread_.join();
  }
  void next(cv::Mat& color, cv::Mat& depth) {
    std::unique_lock lock(mutex_);
    ready_.wait(lock, [&] { return !queue_.empty(); });
    Item item = std::move(queue_.front());
    queue_.pop_front();
    space_.notify_one();
    lock.unlock();
    if (item.error) std::rethrow_exception(item.error);
    color = item.color;
    depth = item.depth;
  }

 private:
  static constexpr size_t kDepth = 8;
  struct Item {
    cv::Mat color, depth;
    std::exception_ptr error;
  };
  std::mutex mutex_;
  std::condition_variable ready_, space_;
  std::deque<Item> queue_;
  bool stop_ = false;
  std::thread thread_;  // last: starts after the queue exists
};

struct EpisodeResult {
  int64_t frames = 0;
  double tracking_s = 0;
  fs::path output;
};

EpisodeResult track_episode(const store::Episode& ep, const TrackStageOptions& o, const std::string& variant,
                            const std::string& hash, const nlohmann::json& config, ProgressBar* progress) {
  const std::string serial = pick_camera(ep, o.camera);
  const store::CameraInfo& cam = ep.camera(serial);
  const geometry::PinholeCamera pin = geometry::PinholeCamera::from_K(cam.K, cam.width, cam.height);
  const cv::Mat color0 = ep.color(serial, 0), depth0 = ep.depth(serial, 0);
  const std::string where = ep.color_path(serial, 0).string();

  std::vector<NamedMask> masks;
  if (o.tracker.kind != TrackerKind::kEndEffector) {
    if (o.objects == ObjectSource::kPrompts) {
      const PromptFile prompts = read_prompts(o.prompts);
      for (const ObjectPrompt& p : prompts_for(prompts, ep.meta().name))
        masks.push_back(segment_prompt(p, color0, depth0, cam.depth_scale, where));
    } else if (o.objects == ObjectSource::kAuto) {
      masks = auto_objects(depth0, pin, cam.depth_scale, ep.T_base_cam(serial, 0), o.auto_options);
    } else {
      masks = ground_truth_masks(ground_truth_dir_for(o.ground_truth, ep.meta().source, ep.meta().name));
    }
    if (masks.empty()) throw Error("no objects selected on the first frame", ErrorContext{where, 0, "objects", {}});
    save_masks(ep.dir() / ("masks_" + variant), masks, color0);
  }
  std::vector<TrackQuery> queries;
  for (const NamedMask& m : masks) {
    SamplingOptions s = o.sampling;
    queries.push_back({m.name, m.mask, sample_points(m.mask, depth0, s, m.name)});
  }

  OnlineTracker tracker(o.tracker, pin, cam.depth_scale);
  const int64_t T = ep.num_frames();
  TrackSet t;
  t.frames = static_cast<int>(T);
  t.tracker = config;
  t.config_hash = hash;
  t.camera = serial;
  t.robot_start_index = ep.meta().robot_start_index;
  std::vector<FrameTracks> frames;
  frames.reserve(static_cast<size_t>(T));
  double tracking_s = 0;
  // PNG decoding costs several times the tracking itself: a reader thread decodes ahead.
  FramePrefetcher prefetch(ep, serial, T);
  for (int64_t i = 0; i < T; ++i) {
    cv::Mat color, depth;
    if (i == 0) color = color0, depth = depth0;
    else prefetch.next(color, depth);
    const TrackerFrame f{color, depth, ep.T_base_cam(serial, i), ep.tcp_pose(i)};
    const auto start = Clock::now();
    frames.push_back(i == 0 ? tracker.start(f, queries) : tracker.update(f));
    tracking_s += std::chrono::duration<double>(Clock::now() - start).count();
    t.timestamp_ms.push_back(ep.timestamp_ms(i));
    if (progress) progress->add(1);
  }
  t.objects = tracker.object_names();
  t.points_per_object = frames.empty() || frames[0].visible.empty() ? 0 : static_cast<int>(frames[0].visible[0].size());
  for (const auto& q : frames[0].visible)
    if (static_cast<int>(q.size()) != t.points_per_object)
      throw Error("objects received different point counts (a mask smaller than K?)", ErrorContext{where, 0, "points_per_object", "lower --points-per-object"});
  const int N = t.num_objects(), K = t.points_per_object;
  t.points.resize(static_cast<size_t>(N) * K * T * 3);
  t.points_cam.resize(t.points.size());
  t.visible.resize(static_cast<size_t>(N) * K * T);
  t.query_px.resize(static_cast<size_t>(N) * K * 2);
  for (int n = 0; n < N; ++n)
    for (int k = 0; k < K; ++k) {
      if (!queries.empty()) {
        t.query_px[(static_cast<size_t>(n) * K + k) * 2] = static_cast<float>(queries[static_cast<size_t>(n)].query_px[static_cast<size_t>(k)].x);
        t.query_px[(static_cast<size_t>(n) * K + k) * 2 + 1] = static_cast<float>(queries[static_cast<size_t>(n)].query_px[static_cast<size_t>(k)].y);
      }
      for (int64_t f = 0; f < T; ++f) {
        const size_t i = t.index(n, k, static_cast<int>(f));
        const auto& fr = frames[static_cast<size_t>(f)];
        for (int c = 0; c < 3; ++c) {
          t.points[i * 3 + c] = static_cast<float>(fr.points_base[static_cast<size_t>(n)][static_cast<size_t>(k)][c]);
          t.points_cam[i * 3 + c] = static_cast<float>(fr.points_cam[static_cast<size_t>(n)][static_cast<size_t>(k)][c]);
        }
        t.visible[i] = fr.visible[static_cast<size_t>(n)][static_cast<size_t>(k)];
      }
    }
  const fs::path out = track_file_path(ep.dir(), variant);
  write_tracks(out, t);
  if (o.render) render_strip(ep, serial, t, ep.dir() / ("tracks_" + variant + ".png"));
  return {T, tracking_s, out};
}

}  // namespace

TrackStageSummary run_track_stage(const TrackStageOptions& o) {
  const auto start = Clock::now();
  TrackStageSummary summary;
  const store::Store st = store::Store::open(o.store);
  std::vector<std::string> names = o.episodes.empty() ? st.episode_names() : o.episodes;
  if (names.empty()) throw Error("store holds no episodes", in_file(o.store.string()));
  if (o.objects == ObjectSource::kPrompts) read_prompts(o.prompts);  // fail early on a bad file
  const std::string variant = o.variant.empty() ? tracker_name(o.tracker.kind) : o.variant;
  const nlohmann::json config = tracker_config_json(o);
  const std::string hash = hash_hex(config.dump());
  std::vector<std::string> todo;
  int64_t total = 0;
  for (const auto& n : names) {
    const store::Episode ep = st.episode(n);
    if (!o.force && stored_config_hash(track_file_path(ep.dir(), variant)) == hash) {
      ++summary.episodes_skipped;
      continue;
    }
    todo.push_back(n);
    total += ep.num_frames();
  }
  ProgressBar progress("track", total, "frames", o.progress);
  std::atomic<size_t> next{0};
  std::mutex mutex;
  std::exception_ptr failure;
  auto worker = [&] {
    for (size_t k; (k = next++) < todo.size();) {
      try {
        const store::Episode ep = st.episode(todo[k]);
        const EpisodeResult r = track_episode(ep, o, variant, hash, config, &progress);
        std::lock_guard lock(mutex);
        ++summary.episodes_tracked;
        summary.frames += r.frames;
        summary.tracking_s += r.tracking_s;
        summary.outputs.push_back(r.output.string());
      } catch (const Error& e) {
        std::lock_guard lock(mutex);
        if (!failure) failure = std::make_exception_ptr(e.with_context(ErrorContext{st.episode_dir(todo[k]).string(), {}, {}, {}}));
        next = todo.size();
      }
    }
  };
  std::vector<std::thread> threads;
  for (int t = 1; t < std::max(1, o.jobs); ++t) threads.emplace_back(worker);
  worker();
  for (auto& t : threads) t.join();
  progress.finish();
  if (failure) std::rethrow_exception(failure);
  std::sort(summary.outputs.begin(), summary.outputs.end());
  summary.elapsed_s = std::chrono::duration<double>(Clock::now() - start).count();
  return summary;
}

perception::TrackerOptions tracker_options_from_json(const nlohmann::json& j) {
  perception::TrackerOptions t;
  t.kind = perception::parse_tracker(j.value("tracker", std::string("3d")));
  t.support_points = j.value("support_points", t.support_points);
  t.lk_window_px = j.value("lk_window_px", t.lk_window_px);
  t.lk_levels = j.value("lk_levels", t.lk_levels);
  t.fb_max_px = j.value("fb_max_px", t.fb_max_px);
  t.inlier_m = j.value("inlier_m", t.inlier_m);
  t.visibility_depth_m = j.value("visibility_depth_m", t.visibility_depth_m);
  t.min_inliers = j.value("min_inliers", t.min_inliers);
  t.ransac_iterations = j.value("ransac_iterations", t.ransac_iterations);
  t.max_step_m = j.value("max_step_m", t.max_step_m);
  t.velocity_damping = j.value("velocity_damping", t.velocity_damping);
  t.keyframe_anchoring = j.value("keyframe_anchoring", t.keyframe_anchoring);
  t.redetect_every = j.value("redetect_every", t.redetect_every);
  t.redetect_min_inliers = j.value("redetect_min_inliers", t.redetect_min_inliers);
  // Keys a tracker version added: a track file without them was made before they existed, so
  // the deploy tracker runs as that one did (features off).
  t.gripper_hypothesis = j.value("gripper_hypothesis", false);
  t.depth_icp = j.value("depth_icp", false);
  t.surface_points = j.value("surface_points", t.surface_points);
  t.icp_iterations = j.value("icp_iterations", t.icp_iterations);
  t.departure_m = j.value("departure_m", t.departure_m);
  t.depth_min_support = j.value("depth_min_support", t.depth_min_support);
  t.depth_min_fraction = j.value("depth_min_fraction", t.depth_min_fraction);
  t.twin_redetect_radius_m = j.value("twin_redetect_radius_m", 1e9);  // older files: re-detection anywhere
  t.occluder_hypothesis = j.value("occluder_hypothesis", false);
  t.carry_over_still_fit = j.value("carry_over_still_fit", false);
  t.support_prior = j.value("support_prior", false);
  t.max_fall_m = j.value("max_fall_m", t.max_fall_m);
  t.gripper_reach_m = j.value("gripper_reach_m", t.gripper_reach_m);
  t.gripper_active_frames = j.value("gripper_active_frames", 1 << 30);  // older files: a parked gripper may hold too
  t.upright_prior = j.value("upright_prior", false);
  t.settle_reseeds = j.value("settle_reseeds", false);
  t.seat_on_base = j.value("seat_on_base", false);
  t.contact_motion = j.value("contact_motion", false);
  t.contact_m = j.value("contact_m", t.contact_m);
  t.color_redetect = j.value("color_redetect", false);
  t.containment_volume = j.value("containment_volume", false);
  t.depth_search = j.value("depth_search", false);
  t.depth_search_m = j.value("depth_search_m", t.depth_search_m);
  t.fit.loss = j.value("loss", std::string("huber")) == "cauchy" ? perception::RigidFitOptions::Loss::kCauchy
                                                                 : perception::RigidFitOptions::Loss::kHuber;
  t.fit.loss_scale_m = j.value("loss_scale_m", t.fit.loss_scale_m);
  return t;
}

perception::SamplingOptions sampling_options_from_json(const nlohmann::json& j) {
  perception::SamplingOptions s;
  s.points_per_object = j.value("points_per_object", s.points_per_object);
  s.method = j.value("sampling", std::string("random")) == "farthest" ? perception::SamplingOptions::Method::kFarthest
                                                                     : perception::SamplingOptions::Method::kRandom;
  s.erode_px = j.value("erode_px", s.erode_px);
  s.seed = j.value("seed", s.seed);
  return s;
}

}  // namespace histpol::perception
