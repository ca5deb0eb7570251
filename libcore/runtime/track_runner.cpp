// Sync and async online tracking with the batch-publication schedule.
#include "libcore/runtime/track_runner.hpp"

#include <algorithm>
#include <chrono>

#include "libcore/base/error.hpp"

namespace histpol::runtime {
using Clock = std::chrono::steady_clock;

TrackingMode parse_tracking_mode(const std::string& name) {
  if (name == "sync") return TrackingMode::kSync;
  if (name == "async") return TrackingMode::kAsync;
  throw Error("unknown tracking mode '" + name + "'", ErrorContext{"", {}, "tracking", "use sync or async"});
}

const char* tracking_mode_name(TrackingMode mode) { return mode == TrackingMode::kSync ? "sync" : "async"; }

int64_t published_frames(const TrackScheduleOptions& o, int64_t t) {
  if (t <= 1) return 1;  // frame 0 is tracked before the first action (start() gives the queries)
  if (o.mode == TrackingMode::kSync) return t;
  const int64_t step = std::max(1, o.track_step);
  const int64_t ready = t - std::max(0, o.latency_frames);
  return std::clamp<int64_t>(ready / step * step, 1, t);
}

TrackRunner::TrackRunner(TrackScheduleOptions schedule, const perception::TrackerOptions& tracker,
                         const geometry::PinholeCamera& camera, double depth_scale)
    : schedule_(schedule), tracker_(tracker, camera, depth_scale) {
  if (schedule_.track_step < 1) throw Error("track_step must be at least 1", ErrorContext{"", {}, "track_step", {}});
  if (schedule_.mode == TrackingMode::kAsync) thread_ = std::thread([this] { loop(); });
}

TrackRunner::~TrackRunner() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  work_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void TrackRunner::start(const cv::Mat& color, const cv::Mat& depth, const Eigen::Matrix4d& T, const Pose7& tcp,
                        std::vector<perception::TrackQuery> queries) {
  if (pushed_ != 0) throw Error("the tracker was already started", ErrorContext{"", pushed_, "tracker", {}});
  Input in{color.clone(), depth.clone(), T, tcp, false, std::move(queries)};
  enqueue(std::move(in));
}

void TrackRunner::push(const cv::Mat& color, const cv::Mat& depth, const Eigen::Matrix4d& T, const Pose7& tcp) {
  if (pushed_ == 0) throw Error("push() before start()", ErrorContext{"", {}, "tracker", {}});
  enqueue(Input{color.clone(), depth.clone(), T, tcp, false, {}});
}

void TrackRunner::push_missing() {
  if (pushed_ == 0) throw Error("push_missing() before start()", ErrorContext{"", {}, "tracker", {}});
  Input in;
  in.missing = true;
  enqueue(std::move(in));
}

void TrackRunner::enqueue(Input input) {
  ++pushed_;
  if (schedule_.mode == TrackingMode::kSync) {
    process(input);
    return;
  }
  {
    std::lock_guard lock(mutex_);
    queue_.push_back(std::move(input));
  }
  work_.notify_one();
}

void TrackRunner::process(const Input& in) {
  perception::FrameTracks out;
  double seconds = 0;
  if (in.missing) {
    std::lock_guard lock(mutex_);
    out = done_.back();
    for (auto& object : out.visible) std::fill(object.begin(), object.end(), uint8_t{0});
  } else {
    const perception::TrackerFrame frame{in.color, in.depth, in.T_base_cam, in.tcp};
    const auto t0 = Clock::now();
    out = in.queries.empty() && !done_.empty() ? tracker_.update(frame) : tracker_.start(frame, in.queries);
    seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  }
  std::lock_guard lock(mutex_);
  if (done_.empty()) names_ = tracker_.object_names();
  done_.push_back(std::move(out));
  stats_.tracker_s += seconds;
  (in.missing ? stats_.missing_frames : stats_.frames) += 1;
  done_cv_.notify_all();
}

void TrackRunner::loop() {
  for (;;) {
    Input in;
    {
      std::unique_lock lock(mutex_);
      work_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (stop_) return;
      in = std::move(queue_.front());
      queue_.pop_front();
    }
    try {
      process(in);
    } catch (...) {
      std::lock_guard lock(mutex_);
      failure_ = std::current_exception();
      done_cv_.notify_all();
      return;
    }
  }
}

void TrackRunner::wait_for(int64_t frames) {
  if (frames > pushed_) throw Error("asked for tracks of frames not pushed yet", ErrorContext{"", frames, "tracker", {}});
  const auto t0 = Clock::now();
  std::unique_lock lock(mutex_);
  done_cv_.wait(lock, [&] { return failure_ || static_cast<int64_t>(done_.size()) >= frames; });
  if (failure_) std::rethrow_exception(failure_);
  stats_.wait_s += std::chrono::duration<double>(Clock::now() - t0).count();
}

TrackHistory TrackRunner::copy_frames(int64_t L) {
  std::lock_guard lock(mutex_);
  TrackHistory h;
  h.frames = L;
  if (done_.empty()) return h;
  h.num_objects = static_cast<int>(done_[0].points_base.size());
  h.points_per_object = h.num_objects ? static_cast<int>(done_[0].points_base[0].size()) : 0;
  const int N = h.num_objects, K = h.points_per_object;
  h.points.resize(static_cast<size_t>(N) * K * L * 3);
  h.visible.resize(static_cast<size_t>(N) * K * L);
  for (int n = 0; n < N; ++n)
    for (int k = 0; k < K; ++k)
      for (int64_t f = 0; f < L; ++f) {
        const size_t i = (static_cast<size_t>(n) * K + k) * L + static_cast<size_t>(f);
        const perception::FrameTracks& fr = done_[static_cast<size_t>(f)];
        const Eigen::Vector3d& p = fr.points_base[static_cast<size_t>(n)][static_cast<size_t>(k)];
        for (int c = 0; c < 3; ++c) h.points[i * 3 + c] = static_cast<float>(p[c]);
        h.visible[i] = fr.visible[static_cast<size_t>(n)][static_cast<size_t>(k)];
      }
  return h;
}

TrackHistory TrackRunner::history(int64_t t) {
  const int64_t L = std::min(published_frames(schedule_, t), pushed_);
  wait_for(L);
  return copy_frames(L);
}

TrackHistory TrackRunner::drain() {
  wait_for(pushed_);
  return copy_frames(pushed_);
}

TrackerStats TrackRunner::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

std::vector<std::string> TrackRunner::object_names() const {
  std::lock_guard lock(mutex_);
  return names_;
}

}  // namespace histpol::runtime
