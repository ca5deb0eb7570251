// Placements and scoop dips from the world after each robot step (trial_records.hpp).
#include "libcore/sim/trial_records.hpp"

#include <cmath>
#include <limits>

namespace histpol::sim {

std::optional<PlacementRecord> placement_of(const World& world, const Event& event) {
  if (event.type != EventType::Land || event.by_hand) return std::nullopt;
  PlacementRecord p;
  p.frame = event.frame;
  p.object = world.object(event.object).spec.name;
  p.support = event.other >= 0 ? world.object(event.other).spec.name : "table";
  const Vec3 at = world.pose(event.object).translation();
  double best = std::numeric_limits<double>::infinity();
  for (int j = 0; j < world.num_objects(); ++j) {
    const ObjectState& o = world.object(j);
    if (j == event.object || o.parent != kParentWorld || o.falling) continue;
    Vec3 offset = at - world.pose(j).translation();
    offset.z() = 0;
    if (offset.norm() < best) {
      best = offset.norm();
      p.nearest = o.spec.name;
      p.offset_m = offset;
    }
  }
  return p;
}

void DipTracker::reset() {
  dips_.clear();
  dip_.reset();
  bin_ = -1;
  seen_outside_ = false;
}

void DipTracker::close() {
  if (dip_) dips_.push_back(*dip_);
  dip_.reset();
  bin_ = -1;
}

void DipTracker::finish() { close(); }

void DipTracker::observe(const World& world, const std::vector<Event>& events, int frame) {
  const int held = world.robot.held;
  if (held < 0 || world.object(held).spec.kind != Kind::Shovel) {
    close();
    seen_outside_ = false;
    return;
  }
  const ObjectState& shovel = world.object(held);
  const Vec3 blade = shovel_blade_point(shovel, world.pose(held));
  bool scooped = false;
  for (const Event& e : events) scooped |= e.type == EventType::Scoop && e.object == held;
  // The candy bin whose dip region holds the blade, if any.
  int bin = -1;
  Vec3 local = Vec3::Zero();
  for (int j = 0; j < world.num_objects() && bin < 0; ++j) {
    const ObjectState& b = world.object(j);
    if (b.spec.kind != Kind::CandyBin) continue;
    const Vec3 l = world.pose(j).inverse() * blade;
    if (std::abs(l.x()) < b.spec.dims[0] + kDipMarginM && std::abs(l.y()) < b.spec.dims[1] + kDipMarginM &&
        l.z() < b.shape.height) {
      bin = j;
      local = l;
    }
  }
  if (dip_ && bin != bin_) close();
  if (bin < 0) {
    seen_outside_ = true;
    return;
  }
  if (!dip_) {
    const bool empty_before = !shovel.loaded || scooped;
    if (!seen_outside_ || !empty_before) return;
    const ScoopZone zone = scoop_zone(world.object(bin));
    dip_ = DipRecord{frame, false, local, Vec3(zone.half_x, zone.half_y, zone.max_z)};
    bin_ = bin;
  }
  if (dip_->loaded) return;  // where it loaded is kept
  if (scooped) {
    dip_->loaded = true;
    dip_->blade_m = local;
  } else if (local.z() < dip_->blade_m.z()) {
    dip_->blade_m = local;
  }
}

}  // namespace histpol::sim
