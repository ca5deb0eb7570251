// Where a policy's open-loop predictions put the grasps of held-out demonstrations. A closed-loop
// miss (docs/metrics.md, "Grasp attempts") mixes the prediction's own error with what the reach
// compounded on the way; this measures the first alone, per closing the demonstrator made, in base
// axes. Used by `histpol evaluate` (evaluate.hpp).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace histpol::trainers {

// Errors of predicted grasp positions against the demonstrated ones (prediction − target), metres,
// base frame.
struct GraspTargetError {
  int64_t predictions = 0;
  std::array<double, 3> bias_m{};          // mean per axis
  std::array<double, 3> sd_m{};            // standard deviation per axis
  double median_horizontal_m = 0;          // median of the xy distance
  // Share within 15 mm horizontally: about the simulator's grasp box (±20 mm across the palm,
  // ±15 mm along the fingers, sim::GraspBox), whatever the gripper's heading.
  double within_15mm = 0;

  nlohmann::json to_json() const;
};

struct GraspTargetSummary {
  int64_t closings = 0;                    // distinct demonstrated closings seen at lead >= 2
  int64_t episodes = 0;                    // episodes with at least one of them
  // At the demonstrated closing's own chunk step: where the prediction made `lead` frames earlier
  // puts the TCP at that frame. Includes timing: a slower predicted descent shows as a z error.
  GraspTargetError same_step;
  // Where the predicted chunk itself closes the gripper (its width first 5 mm under the open
  // width the demonstrator closed from), against the demonstrated closing: timing-free. Only
  // chunks that close within the horizon count (`predictions` says how many did).
  GraspTargetError predicted_close;
  // The same two for each episode's first closing only (the reach from the ready pose: the
  // first object's grasp).
  GraspTargetError first_same_step, first_predicted_close;
  // first_same_step split by lead: 2 .. H/2 - 1 frames ahead, and H/2 .. H - 1.
  GraspTargetError first_near, first_far;
  // The first closing as the episode's first sample predicts it, from the ready pose: the
  // prediction a closed-loop reach commits to first. A policy that refines its target on the way
  // in only because the demonstrated path already points at the object (small errors at short
  // leads) cannot do so on its own, off-target path; then its closed-loop first grasps miss
  // about as this row does.
  GraspTargetError from_start, from_start_predicted_close;

  nlohmann::json to_json() const;
};

// Collects (predicted chunk, demonstrated chunk) pairs and finds the closings in them.
class GraspTargets {
 public:
  // A closing onset is a chunk step k >= 2 whose commanded width falls more than 1 mm below step
  // k − 1 while k − 1 did not fall, and the TCP stays within 5 mm from k − 1 to k + 3 (or the
  // chunk's end): the gripper starts to close on something there. The stillness tells a grasp
  // from the pre-shaping of the fingers during a reach. Steps 0 and 1 cannot be told from the
  // middle of a closing, so leads 0 and 1 are not scored.
  static constexpr double kCloseDropM = 0.001;
  static constexpr double kStillM = 0.005;
  // The predicted chunk "closes" at its first step this far under the demonstrated open width.
  static constexpr double kPredictedCloseM = 0.005;

  explicit GraspTargets(int horizon) : horizon_(horizon) {}

  // pred and target: [horizon x 10] actions in physical units (xyz metres, rotation 6D, gripper
  // width metres) of the sample at `frame` of `episode`; `episode_start`: it is the episode's
  // first sample.
  void add(const std::string& episode, int64_t frame, bool episode_start, const double* pred, const double* target);

  GraspTargetSummary summary() const;

 private:
  struct Prediction {
    std::string episode;
    int64_t closing_frame = 0;
    int lead = 0;
    bool from_start = false;
    std::array<double, 3> same_step_m{};
    bool closes = false;
    std::array<double, 3> at_close_m{};
  };
  int horizon_;
  std::vector<Prediction> predictions_;
};

}  // namespace histpol::trainers
