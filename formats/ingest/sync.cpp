// Nearest-neighbour synchronisation with a tolerance.
#include "formats/ingest/sync.hpp"

#include <algorithm>
#include <cstdlib>

#include "libcore/base/error.hpp"

namespace histpol::ingest {

void require_increasing(const std::vector<int64_t>& ts, const std::string& where, const std::string& field) {
  for (size_t i = 1; i < ts.size(); ++i)
    if (ts[i] <= ts[i - 1])
      throw Error("non-monotonic timestamps: " + std::to_string(ts[i - 1]) + " then " + std::to_string(ts[i]),
                  ErrorContext{where, static_cast<int64_t>(i), field, "the recording's clock went backwards; fix or drop this episode"});
}

SyncResult synchronize(const std::vector<int64_t>& reference, const std::vector<Stream>& streams, int64_t tolerance_ms) {
  SyncResult r;
  r.matched.resize(streams.size());
  std::vector<std::vector<bool>> used(streams.size());
  for (size_t s = 0; s < streams.size(); ++s) used[s].assign(streams[s].timestamps.size(), false);
  for (size_t i = 0; i < reference.size(); ++i) {
    const int64_t t = reference[i];
    std::vector<size_t> picks(streams.size());
    std::string missing;
    for (size_t s = 0; s < streams.size() && missing.empty(); ++s) {
      const auto& ts = streams[s].timestamps;
      auto it = std::lower_bound(ts.begin(), ts.end(), t);
      size_t best = ts.size();
      int64_t gap = INT64_MAX;
      if (it != ts.end()) {
        best = static_cast<size_t>(it - ts.begin());
        gap = *it - t;
      }
      if (it != ts.begin() && t - *(it - 1) <= gap) {
        best = static_cast<size_t>(it - ts.begin()) - 1;
        gap = t - *(it - 1);
      }
      if (best == ts.size() || gap > tolerance_ms) missing = streams[s].name;
      else picks[s] = best;
    }
    if (!missing.empty()) {
      ++r.dropped["no " + missing + " sample within " + std::to_string(tolerance_ms) + " ms"];
      continue;
    }
    r.reference_index.push_back(i);
    for (size_t s = 0; s < streams.size(); ++s) {
      r.matched[s].push_back(picks[s]);
      used[s][picks[s]] = true;
      r.max_gap_ms = std::max<int64_t>(r.max_gap_ms, std::llabs(streams[s].timestamps[picks[s]] - t));
    }
  }
  // Samples of other cameras that no reference frame claimed are reported as dropped.
  for (size_t s = 0; s < streams.size(); ++s) {
    if (streams[s].name.rfind("camera", 0) != 0) continue;
    const auto unused = std::count(used[s].begin(), used[s].end(), false);
    if (unused > 0) r.dropped[streams[s].name + " frames without a partner"] += unused;
  }
  return r;
}

}  // namespace histpol::ingest
