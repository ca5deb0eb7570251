// The chain every store-based test fixture starts with: a source folder (a simulator recording
// or a RISE-layout fixture) ingested into an episode store, then tracked, all quietly.
#pragma once

#include <filesystem>

#include "formats/ingest/ingest.hpp"
#include "libcore/perception/track_stage.hpp"

namespace histpol::test {

// Ingests `source` into `store`, then runs the track stage with `track` (its store and progress
// are set here) and returns `store`.
inline std::filesystem::path ingest_and_track(const std::filesystem::path& source, const std::filesystem::path& store,
                                              perception::TrackStageOptions track = {}) {
  ingest::IngestOptions io;
  io.source = source;
  io.out = store;
  io.progress = false;
  ingest::run_ingest(io);
  track.store = store;
  track.progress = false;
  perception::run_track_stage(track);
  return store;
}

}  // namespace histpol::test
