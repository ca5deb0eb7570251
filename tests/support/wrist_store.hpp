// A simulator recording with the wrist camera, ingested and tracked with end-effector points
// (the cheapest tracker): the fixture of the wrist-camera dataset, export and deploy tests.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "libcore/sim/record.hpp"
#include "tests/support/tracked_store.hpp"

namespace histpol::test {

inline constexpr int kWristStoreWidth = 160, kWristStoreHeight = 120;
inline constexpr uint64_t kWristStoreSeed = 5;  // episode k has seed kWristStoreSeed + k

// Records `episodes` episodes of `task` at 160 x 120 under root/rec (with the wrist camera
// unless `wrist` is false) and returns the tracked store root/store; tracks are variant "ee".
inline std::filesystem::path wrist_store(const std::filesystem::path& root, const std::string& task, int episodes,
                                         bool wrist = true) {
  sim::RecordOptions r;
  r.task = task;
  r.episodes = episodes;
  r.seed = kWristStoreSeed;
  r.out = root / "rec";
  r.width = kWristStoreWidth;
  r.height = kWristStoreHeight;
  r.wrist_camera = wrist;
  sim::record(r);
  perception::TrackStageOptions to;
  to.tracker.kind = perception::TrackerKind::kEndEffector;
  to.variant = "ee";
  return ingest_and_track(root / "rec", root / "store", to);
}

}  // namespace histpol::test
