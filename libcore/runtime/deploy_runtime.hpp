// The deploy runtime: a sim::Policy around a ChunkPolicy. Per control step it
//   1. feeds the camera frame to the tracker (sync or async, track_runner.hpp); on the first
//      frame of a trial it selects spec.objects by the simulator's ground-truth masks (SAM-2's
//      role, as `histpol sim record` writes them) and samples K points per object exactly as
//      `histpol track` does;
//   2. every `inference_every` steps builds the policy input exactly as the dataset does
//      (dataset/observation.hpp; normalised proprioception and track history [0, L)), predicts a
//      chunk and de-normalises it;
//   3. combines the actions due now by temporal ensembling (ensemble.hpp);
//   4. passes the result through the safety filter and the observation watchdog (safety.hpp).
#pragma once

#include <memory>
#include <optional>

#include "libcore/runtime/chunk_policy.hpp"
#include "libcore/runtime/ensemble.hpp"
#include "libcore/runtime/oracle_tracks.hpp"
#include "libcore/runtime/safety.hpp"
#include "libcore/runtime/track_runner.hpp"
#include "libcore/sim/evaluate.hpp"

namespace histpol::runtime {

struct RuntimeOptions {
  TrackScheduleOptions tracking;         // sync by default; async with batches of 8 frames
  int inference_every = 4;               // query the policy every N control steps (RISE command_eval)
  EnsembleOptions ensemble;              // act, k = 0.01
  std::optional<SafetyOptions> safety;   // default: the bundle's (PolicySpec::safety)
  bool preload = true;                   // feed the pre-loaded frames (guess tasks) to the tracker
};

// What happened in one trial, beyond the task's own scoring.
struct RuntimeStats {
  int64_t steps = 0;            // act() calls
  int64_t preload_frames = 0;   // observe_preload() calls (fed to the tracker only with preload)
  int64_t queries = 0;          // policy predictions
  int64_t rejected_chunks = 0;  // chunks with NaN/Inf, not ensembled
  int64_t starved_steps = 0;    // steps no chunk covered (the last command was held)
  double predict_s = 0;         // inside ChunkPolicy::predict
  double act_s = 0;             // inside act(): inputs, tracker waits (and sync tracking), policy, filters
  int64_t lag_samples = 0;      // one per query that used tracks
  double lag_sum = 0;
  int64_t lag_max = 0;          // frames of [0, t) the history lacked at a query
  TrackerStats tracker;
  SafetyCounters safety;
  RuntimeStats& operator+=(const RuntimeStats& o);
  double lag_mean() const { return lag_samples ? lag_sum / lag_samples : 0; }
};

// A ChunkPolicy that needs the simulator's true state (the scripted expert as an upper bound).
class SimAttachedPolicy {
 public:
  virtual ~SimAttachedPolicy() = default;
  virtual void attach(sim::SimEnv& env) = 0;
};

class DeployRuntime : public sim::Policy {
 public:
  DeployRuntime(ChunkPolicy& policy, RuntimeOptions options);
  ~DeployRuntime() override;

  void reset(uint64_t seed, sim::SimEnv& env) override;
  void observe_preload(const sim::Observation& obs) override;
  sim::Action act(const sim::Observation& obs) override;

  // Of the current (or last) trial. finish_trial() joins the tracker and fills the tracker stats.
  const RuntimeStats& stats() const { return stats_; }
  RuntimeStats finish_trial();
  // The tracks of the current trial so far (all pushed frames), for tests.
  TrackHistory tracks();
  const SafetyOptions& safety_options() const { return safety_options_; }

 private:
  void feed_tracker(const sim::Observation& obs);
  void query(const sim::Observation& obs);
  const sim::CameraImage& camera(const sim::Observation& obs) const;  // the policy's main camera
  const sim::CameraImage& camera(const sim::Observation& obs, const std::string& serial) const;  // empty: the first

  ChunkPolicy& policy_;
  const PolicySpec spec_;
  RuntimeOptions options_;
  SafetyOptions safety_options_;
  sim::SimEnv* env_ = nullptr;  // for the first frame's ground-truth masks
  std::unique_ptr<TrackRunner> tracker_;
  std::unique_ptr<OracleTracks> oracle_;  // instead of tracker_ when spec.oracle_tracks
  int64_t first_tracked_frame_ = -1;
  TemporalEnsemble ensemble_;
  SafetyFilter safety_;
  Watchdog watchdog_;
  int64_t step_ = 0;
  RuntimeStats stats_;
};

}  // namespace histpol::runtime
