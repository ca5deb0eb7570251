// Timestamp synchronisation of several streams (cameras, TCP, gripper) onto a reference clock,
// as the RH20T converter does: a reference frame is kept only if every stream has a sample
// within the tolerance; frames without a partner are counted by reason, never misaligned.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace histpol::ingest {

struct Stream {
  std::string name;                 // e.g. "camera 750612070851", "tcp"
  std::vector<int64_t> timestamps;  // strictly increasing
};

struct SyncResult {
  std::vector<size_t> reference_index;       // kept reference frames
  std::vector<std::vector<size_t>> matched;  // per stream, the sample index for each kept frame
  std::map<std::string, int64_t> dropped;    // reason -> frames
  int64_t max_gap_ms = 0;
};

// Throws histpol::Error if a stream's timestamps are not strictly increasing.
void require_increasing(const std::vector<int64_t>& timestamps, const std::string& where,
                        const std::string& field);

SyncResult synchronize(const std::vector<int64_t>& reference, const std::vector<Stream>& streams,
                       int64_t tolerance_ms);

}  // namespace histpol::ingest
