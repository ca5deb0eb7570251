// Placements and scoop dips, taken from the world after each robot step (SimEnv): where the objects
// the robot let go came to rest, and where the shovel's blade went into the candy bin. Diagnostics
// of execution, like the grasp attempts, not metrics of the paper (docs/metrics.md).
#pragma once

#include <optional>
#include <vector>

#include "libcore/sim/metrics.hpp"
#include "libcore/sim/world.hpp"

namespace histpol::sim {

// The placement a robot's Land event ends; nullopt for any other event.
std::optional<PlacementRecord> placement_of(const World& world, const Event& event);

// Dips of the held shovel into a candy bin (DipRecord). A dip begins when the blade of a held,
// empty shovel enters the bin's footprint widened by kDipMarginM, below the rim, from outside it
// (so the blade of a shovel grasped beside the bin does not count), and ends when it leaves.
class DipTracker {
 public:
  static constexpr double kDipMarginM = 0.03;
  void reset();
  void observe(const World& world, const std::vector<Event>& events, int frame);  // after a robot step
  void finish();                                                                  // the trial ended
  const std::vector<DipRecord>& dips() const { return dips_; }

 private:
  void close();
  std::vector<DipRecord> dips_;
  std::optional<DipRecord> dip_;
  int bin_ = -1;               // the bin of the dip in progress
  bool seen_outside_ = false;  // the held shovel's blade has been outside every bin's region
};

}  // namespace histpol::sim
