// The deploy runtime's tracker: perception::OnlineTracker fed live frames, either in the control
// loop (sync) or on its own thread (async), with the reference's TAPIP3D schedule emulated in
// virtual time (reference-implementation.md Sec. 2.6: a 16-frame window run every 8 frames, so
// the newest <= 7 frames have no tracks; paper Sec. III-D: the lag random drop trains for).
//
// Frames are numbered from the first tracked frame (0). At step t the policy is entitled to the
// history frames [0, published_frames(t)):
//   sync   t (every frame before t; the tracker ran in the loop)
//   async  max(1, floor((t - latency) / track_step) * track_step), capped at t: whole batches of
//          track_step frames, each published once its last frame is tracked
// so the policy sees the same tracks for a seed whatever the machine speed. The async thread
// consumes frames as they arrive; the policy waits only when its entitled batch is not done yet.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "libcore/geometry/camera.hpp"
#include "libcore/perception/point_tracker.hpp"

namespace histpol::runtime {

enum class TrackingMode { kSync, kAsync };
TrackingMode parse_tracking_mode(const std::string& name);  // sync | async
const char* tracking_mode_name(TrackingMode mode);

struct TrackScheduleOptions {
  TrackingMode mode = TrackingMode::kSync;
  int track_step = 8;      // async: frames per published batch (TAPIP3D: a run every 8 frames)
  int latency_frames = 0;  // async: extra virtual delay before a batch is published
};

// History frames the policy may use at step t (t >= 0 counts tracked frames); always >= 1.
int64_t published_frames(const TrackScheduleOptions& options, int64_t t);

// Absolute tracks of frames [0, frames), row-major [N, K, frames, 3] (base frame, metres) and
// visibility [N, K, frames]: the layout of the dataset's tracks.npy (dataset::TrackHistoryView).
struct TrackHistory {
  int num_objects = 0, points_per_object = 0;
  int64_t frames = 0;
  std::vector<float> points;
  std::vector<uint8_t> visible;
};

struct TrackerStats {
  int64_t frames = 0;          // frames tracked
  int64_t missing_frames = 0;  // frames that never arrived (held positions, invisible)
  double tracker_s = 0;        // compute inside the tracker
  double wait_s = 0;           // time the policy loop spent waiting for the tracker
  double hz() const { return tracker_s > 0 ? frames / tracker_s : 0; }
};

class TrackRunner {
 public:
  TrackRunner(TrackScheduleOptions schedule, const perception::TrackerOptions& tracker,
              const geometry::PinholeCamera& camera, double depth_scale);
  ~TrackRunner();
  TrackRunner(const TrackRunner&) = delete;
  TrackRunner& operator=(const TrackRunner&) = delete;

  // Frame 0, with the objects and their query points.
  void start(const cv::Mat& color_bgr, const cv::Mat& depth_u16, const Eigen::Matrix4d& T_base_cam, const Pose7& tcp,
             std::vector<perception::TrackQuery> queries);
  // The next frame (copied), or a frame whose observation never arrived.
  void push(const cv::Mat& color_bgr, const cv::Mat& depth_u16, const Eigen::Matrix4d& T_base_cam, const Pose7& tcp);
  void push_missing();
  int64_t frames_pushed() const { return pushed_; }

  // Frames [0, published_frames(t)), waiting for the tracker if they are not all tracked yet.
  TrackHistory history(int64_t t);
  // Everything tracked so far, after waiting for every pushed frame (for tests and recording).
  TrackHistory drain();
  TrackerStats stats() const;
  std::vector<std::string> object_names() const;

 private:
  struct Input {
    cv::Mat color, depth;
    Eigen::Matrix4d T_base_cam = Eigen::Matrix4d::Identity();
    Pose7 tcp = Pose7::Zero();
    bool missing = false;
    std::vector<perception::TrackQuery> queries;  // frame 0 only
  };
  void enqueue(Input input);
  void process(const Input& input);  // runs the tracker on one frame, appends to done_
  void loop();
  TrackHistory copy_frames(int64_t frames);
  void wait_for(int64_t frames);

  TrackScheduleOptions schedule_;
  perception::OnlineTracker tracker_;
  int64_t pushed_ = 0;

  mutable std::mutex mutex_;
  std::condition_variable work_, done_cv_;
  std::deque<Input> queue_;
  std::vector<perception::FrameTracks> done_;  // one per tracked frame
  std::vector<std::string> names_;
  TrackerStats stats_;
  std::exception_ptr failure_;
  bool stop_ = false;
  std::thread thread_;  // async only; last, so it starts after the members it uses
};

}  // namespace histpol::runtime
