// The anchor probe of `histpol evaluate --anchors PNG`: which object an anchored HistACT
// (policy.act_object_anchors, libcore/policy/object_anchor.hpp) chooses for each position it
// predicts, against the object the demonstration's TCP is at. The anchors are a soft choice;
// this makes it visible, so a miss can be read as a wrong choice (the policy went for the other
// toy, or for no object) or as a wrong offset from the right one.
//
// "The object the demonstration is at", for chunk step k of a sample: the object whose current
// position (the mean of its tracked points at the sample's last history frame) lies horizontally
// nearest the demonstrated TCP at step k, if within kAtObjectM; otherwise none. A held object
// moves with the hand, so while carrying, the held object is the one the TCP is at for the
// nearest steps, and the place it is carried to for the far ones.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace histpol::trainers {

struct AnchorChoiceSummary {
  std::vector<std::string> choices;  // the N objects, then "none"
  // steps[d][c]: chunk steps whose demonstrated TCP is at choice d and whose largest anchor
  // weight is on choice c.
  std::vector<std::vector<int64_t>> steps;
  std::vector<double> weight_on_demonstrated;  // per d: the mean weight the policy puts on d
  int64_t total = 0;
  // Share of steps whose largest weight is on an object within kAtObjectM of the demonstrated
  // TCP, or on none where no object is: a toy standing on a coaster puts both at the TCP, and
  // either is a right choice there.
  double agreement = 0;

  nlohmann::json to_json() const;
};

class AnchorProbe {
 public:
  static constexpr double kAtObjectM = 0.03;

  AnchorProbe(std::vector<std::string> objects, int horizon);

  // One sample: `weights` its [horizon x (N + 1)] anchor weights (ActPolicy::anchor_weights),
  // `target` its demonstrated chunk [horizon x 10] in base metres, `objects_m` the N objects'
  // current positions in base metres.
  void add(const std::string& episode, int64_t frame, const float* weights, const double* target,
           const std::vector<Eigen::Vector3d>& objects_m);

  AnchorChoiceSummary summary() const;

  // One band per episode (the first kMaxEpisodesDrawn, in the order seen), frames left to
  // right: the weight of each choice at chunk step 0 (the next action) and at the last chunk
  // step (where the chunk is heading), with a red dot on the choice the demonstration is at.
  static constexpr int kMaxEpisodesDrawn = 10;
  void write_png(const std::filesystem::path& png) const;

 private:
  // The choices within kAtObjectM of the demonstrated TCP at one chunk step, as a bit mask
  // (bit N: none, when no object is), and the nearest of them.
  struct AtTarget {
    uint64_t within = 0;
    int nearest = 0;
  };
  AtTarget at_target(const double* target_step,
                     const std::vector<Eigen::Vector3d>& objects_m) const;

  struct Row {
    std::string episode;
    int64_t frame = 0;
    std::vector<float> weights;          // [horizon x (N + 1)]
    std::vector<AtTarget> demonstrated;  // [horizon]
  };
  std::vector<std::string> objects_;
  int horizon_;
  std::vector<Row> rows_;
};

}  // namespace histpol::trainers
