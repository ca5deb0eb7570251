// Oracle tracking for deploy: the true trajectories of the query points, read from the live
// simulator instead of estimated from images. A policy trained on oracle tracks
// (`histpol track-eval --write-oracle`) deploys with these, so its closed-loop result is what a
// perfect tracker would give; the async schedule (published_frames) still applies, so random
// drop and tracker lag are studied exactly as with the real tracker.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "libcore/perception/point_tracker.hpp"
#include "libcore/runtime/track_runner.hpp"
#include "libcore/sim/env.hpp"

namespace histpol::runtime {

class OracleTracks {
 public:
  explicit OracleTracks(TrackScheduleOptions schedule) : schedule_(schedule) {}

  // Frame 0: identifies each query pixel with a surface point of its object (a pixel just off
  // the object moves to the object's nearest pixel of the query mask), then records frame 0.
  void start(sim::SimEnv& env, const std::vector<perception::TrackQuery>& queries);
  // Records the true state of every point at env's current frame.
  void push(sim::SimEnv& env);
  // A frame whose observation never arrived: positions held, invisible (as TrackRunner does).
  void push_missing();

  TrackHistory history(int64_t t) const;  // frames [0, published_frames(t)), as TrackRunner
  TrackHistory all() const;
  const TrackerStats& stats() const { return stats_; }

 private:
  TrackHistory copy(int64_t frames) const;

  TrackScheduleOptions schedule_;
  int num_objects_ = 0, points_per_object_ = 0;
  std::vector<std::pair<int, sim::Vec3>> points_;   // (object index, object-frame point), [N*K]
  std::vector<std::vector<float>> frames_xyz_;      // per frame: N*K*3
  std::vector<std::vector<uint8_t>> frames_visible_;
  TrackerStats stats_;
};

}  // namespace histpol::runtime
