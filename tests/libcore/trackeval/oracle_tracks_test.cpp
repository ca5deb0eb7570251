// Oracle tracks: the ground-truth trajectories of the tracker's own query points score perfectly
// against the ground truth, keep the source's queries and settings, and refuse bad requests.
#include "libcore/trackeval/oracle_tracks.hpp"

#include <gtest/gtest.h>
#include <filesystem>

#include "libcore/base/error.hpp"
#include "libcore/perception/track_file.hpp"
#include "libcore/perception/track_stage.hpp"
#include "libcore/sim/record.hpp"
#include "libcore/trackeval/track_eval.hpp"
#include "tests/support/scratch.hpp"
#include "tests/support/tracked_store.hpp"

namespace histpol::trackeval {
namespace {
namespace fs = std::filesystem;

// One short guess_easy recording (the hand carries the toy: the hardest object to track),
// ingested and tracked in 3D.
const fs::path& tracked_store() {
  static const fs::path store = [] {
    const fs::path root = test::scratch_dir("oracle");
    sim::RecordOptions r;
    r.task = "guess_easy";
    r.episodes = 1;
    r.seed = 3;
    r.out = root / "rec";
    r.width = 320;
    r.height = 240;
    sim::record(r);
    perception::TrackStageOptions to;
    to.sampling.points_per_object = 4;
    return test::ingest_and_track(root / "rec", root / "store", to);
  }();
  return store;
}

fs::path episode_dir() { return tracked_store() / "episodes" / "episode_0000"; }

TEST(OracleTracks, ScorePerfectlyAndKeepTheSourceQueries) {
  OracleOptions o;
  o.store = tracked_store();
  const OracleSummary s = write_oracle_tracks(o);
  EXPECT_EQ(s.episodes, 1);
  EXPECT_EQ(s.points, 5 * 4);  // box_0, box_1, lid_0, lid_1, toy
  const perception::TrackSet source = perception::read_tracks(perception::track_file_path(episode_dir(), "3d"));
  const perception::TrackSet oracle = perception::read_tracks(perception::track_file_path(episode_dir(), "gt"));
  EXPECT_EQ(oracle.objects, source.objects);
  EXPECT_EQ(oracle.query_px, source.query_px);
  EXPECT_EQ(oracle.frames, source.frames);
  EXPECT_EQ(oracle.robot_start_index, source.robot_start_index);
  EXPECT_TRUE(oracle.tracker.value("oracle", false));
  EXPECT_EQ(oracle.tracker.value("tracker", ""), source.tracker.value("tracker", ""));

  EvalOptions e;
  e.store = tracked_store();
  e.variant = "gt";
  const Metrics m = Metrics::from(evaluate_tracks(e).total);
  EXPECT_GT(m.points, 0);
  // Points relocated off a mask edge are scored at their first-frame pixel, a few mm away at most.
  EXPECT_GE(m.within_1cm, 0.97);
  EXPECT_DOUBLE_EQ(m.oa, 1.0);  // visibility is the ground truth's own
  // The toy travels into a box during the pre-load: its oracle track moves that far.
  const int toy = static_cast<int>(std::find(oracle.objects.begin(), oracle.objects.end(), "toy") - oracle.objects.begin());
  ASSERT_LT(toy, oracle.num_objects());
  const size_t first = oracle.index(toy, 0, 0), last = oracle.index(toy, 0, static_cast<int>(oracle.robot_start_index) - 1);
  const double moved = std::hypot(oracle.points[last * 3] - oracle.points[first * 3], oracle.points[last * 3 + 1] - oracle.points[first * 3 + 1]);
  EXPECT_GT(moved, 0.1);
}

TEST(OracleTracks, RefuseToOverwriteTheirSourceAndNeedGroundTruth) {
  OracleOptions o;
  o.store = tracked_store();
  o.variant = "3d";
  EXPECT_THROW(write_oracle_tracks(o), Error);
  o.variant = "gt2";
  o.ground_truth = tracked_store() / "no_such_folder";
  EXPECT_THROW(write_oracle_tracks(o), Error);
  o.ground_truth.clear();
  o.source_variant = "2d";  // never tracked
  EXPECT_THROW(write_oracle_tracks(o), Error);
}

}  // namespace
}  // namespace histpol::trackeval
