// Synchronisation: nearest partner within tolerance, drops counted by reason, never misaligned.
#include "formats/ingest/sync.hpp"

#include <gtest/gtest.h>

#include "libcore/base/error.hpp"

using namespace histpol;
using namespace histpol::ingest;

TEST(Sync, MatchesNearestWithinToleranceAndDropsTheRest) {
  const std::vector<int64_t> ref = {0, 100, 200, 300, 400};
  const std::vector<Stream> streams = {{"camera B", {5, 98, 340, 399}}, {"tcp", {0, 100, 200, 300, 400}}};
  const SyncResult r = synchronize(ref, streams, 30);
  EXPECT_EQ(r.reference_index, (std::vector<size_t>{0, 1, 4}));  // 200 and 300 have no camera B frame within 30 ms
  EXPECT_EQ(r.matched[0], (std::vector<size_t>{0, 1, 3}));
  EXPECT_EQ(r.matched[1], (std::vector<size_t>{0, 1, 4}));
  EXPECT_EQ(r.dropped.at("no camera B sample within 30 ms"), 2);
  EXPECT_EQ(r.dropped.at("camera B frames without a partner"), 1);  // the frame at 340
  EXPECT_EQ(r.max_gap_ms, 5);
}

TEST(Sync, NonMonotonicTimestampsAreRejectedWithTheirIndex) {
  try {
    require_increasing({10, 20, 15}, "cam/timestamps.npy", "color");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(*e.context().frame, 2);
    EXPECT_NE(std::string(e.what()).find("non-monotonic"), std::string::npos);
  }
}
