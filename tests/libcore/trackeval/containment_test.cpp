// Containment and tracking on guess_hard: the toy's track, at the robot's start, ends nearest the box that
// holds it — exactly so for oracle tracks, and for the 3D tracker on full-size episodes in which
// the hand hides the toy, drops it into a box, closes it and shuffles the boxes (seeds of the
// 50-episode measurement in docs/results.md: 9, where the tracker must carry the toy into its box
// by its colour and keep it there through the shuffle; 3 and 8, which it used to get wrong; 5001,
// the second episode of the 3-seed table, in which a covering lid was taken for a container);
// and objects the hand moves (seeds 11, 48, 47, 2, 39: a lifted lid, a box set down, the lost
// toy, a box set down tilted, a lid set back down off its box).
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <map>

#include "libcore/sim/record.hpp"
#include "libcore/trackeval/oracle_tracks.hpp"
#include "libcore/trackeval/track_eval.hpp"
#include "tests/support/scratch.hpp"
#include "tests/support/tracked_store.hpp"

namespace histpol::trackeval {
namespace {
namespace fs = std::filesystem;

// A one-episode guess_hard store for `seed`, tracked (3D) and with oracle tracks; made once.
fs::path make_store(uint64_t seed) {
    const fs::path root = test::scratch_dir("containment_" + std::to_string(seed));  // removed when the program exits
    sim::RecordOptions r;
    r.task = "guess_hard";
    r.episodes = 1;
    r.seed = seed;
    r.depth_noise = true;
    r.threads = 1;
    r.out = root / "rec";
    sim::record(r);
    perception::TrackStageOptions to;
    to.jobs = 1;
    const fs::path store = test::ingest_and_track(root / "rec", root / "store", to);
    fs::remove_all(root / "rec" / "train");  // the store has the frames; the ground truth stays
    OracleOptions oracle;
    oracle.store = store;
    write_oracle_tracks(oracle);
    return store;
}

const fs::path& guess_hard_store(uint64_t seed) {
  static std::map<uint64_t, fs::path> stores;
  if (!stores.count(seed)) stores[seed] = make_store(seed);
  return stores.at(seed);
}

EvalReport evaluate(const std::string& variant, uint64_t seed = 9) {
  EvalOptions e;
  e.store = guess_hard_store(seed);
  e.variant = variant;
  return evaluate_tracks(e);
}

TEST(Containment, OracleToyTrackEndsInTheBoxThatHoldsIt) {
  const EvalReport r = evaluate("gt");
  ASSERT_EQ(r.containment.count("guess_hard"), 1u);
  const ContainmentCounts& c = r.containment.at("guess_hard");
  EXPECT_EQ(c.episodes, 1);
  EXPECT_EQ(c.toy_in_correct_box, 1);
  EXPECT_EQ(c.toy_at_correct_box_track, 1);
  EXPECT_TRUE(c.wrong.empty());
  EXPECT_EQ(r.to_json()["containment"]["guess_hard"]["toy_in_correct_box"], 1);
}

TEST(Containment, TrackerCarriesTheToyIntoItsBoxAndThroughTheShuffle) {
  const EvalReport r = evaluate("3d");
  const ContainmentCounts& c = r.containment.at("guess_hard");
  EXPECT_EQ(c.toy_in_correct_box, 1);
  // The toy is seen again when the robot opens its box: its points are within 2 cm there too.
  const double toy = Metrics::from(r.by_object.at("guess_hard/toy")).within_2cm, all = Metrics::from(r.total).within_2cm;
  EXPECT_GE(toy, 0.9);
  EXPECT_GE(all, 0.7);
  std::printf("guess_hard seed 9: toy %.1f %%, all objects %.1f %% within 2 cm\n", 100 * toy, 100 * all);
}

// Seed 3: the closed box's lid covers the toy inside as much as the box does, and the box's track
// jitters by millimetres while it stands; the toy must still be found contained in the box and
// stay with it when the hand then carries the box off. (Once the robot opens the box, the toy's
// track is 1.7 cm off, 26 of its 42 depth-confirmed points showing its colour; before the depth
// search's colour rule it was moved to the box's inner wall, 0 of 70 points of its colour, which
// happened to lie within 2 cm: 98.5 % then, 77 % now.)
TEST(Containment, TrackerKeepsTheToyInItsBoxWhenTheLidAlsoCoversIt) {
  const EvalReport r = evaluate("3d", 3);
  EXPECT_EQ(r.containment.at("guess_hard").toy_in_correct_box, 1);
  EXPECT_GE(Metrics::from(r.by_object.at("guess_hard/toy")).within_2cm, 0.75);
}

// Seed 8: the hand carries the toy's box to the spare place and the box's track is lost there; it
// must not sink into the table (it would lose contact with its own lid, which the tracker follows
// back to the box's new place), so the toy riding in it ends in the right box.
TEST(Containment, TrackerFollowsACarriedBoxByItsLidInsteadOfSinkingIt) {
  const EvalReport r = evaluate("3d", 8);
  EXPECT_EQ(r.containment.at("guess_hard").toy_in_correct_box, 1);
  EXPECT_GE(Metrics::from(r.by_object.at("guess_hard/box_1")).within_2cm, 0.6);
}

// Seed 5001: during the shuffle the toy's track is taken for seen (on its box's front wall) and
// drops out of its box; the lost toy then lies on the table behind the other box, whose lid
// covers it from the camera. Covered is not contained: the toy is neither inside the lid's volume
// (a lid a centimetre thick, far above it) nor under it, so it must not ride with that lid
// (it did: the toy ended nearest the wrong box), and a contained toy is not seen on its
// container's wall.
TEST(Containment, TrackerDoesNotTakeACoveringLidForTheToysContainer) {
  const EvalReport r = evaluate("3d", 5001);
  EXPECT_EQ(r.containment.at("guess_hard").toy_in_correct_box, 1);
  EXPECT_EQ(r.containment.at("guess_hard").toy_at_correct_box_track, 1);
}

// The hand lifts lid_0 off its box (seed 11). Lucas-Kanade holds it still: its points move less
// than the inlier distance at first, and points looked up where it was lie on the box's rim, so
// the still fit wins on points although the depth sees through it. The hand's step, refined by
// ICP, explains the depth clearly better and must win (without it: lid_0 14 % within 2 cm).
TEST(TrackerGuessHard, FollowsALidTheHandLiftsOffItsBox) {
  const EvalReport r = evaluate("3d", 11);
  EXPECT_GE(Metrics::from(r.by_object.at("guess_hard/lid_0")).within_2cm, 0.8);
}

// The hand sets box_1 down after the shuffle (seed 48) 14 cm from the parked robot's TCP. Its
// track keeps the height it was carried at (vertical stripes, a plane to the depth), and the
// support prior must lower it: a robot that has not moved for a second holds nothing (without
// that rule: box_1 75 % within 2 cm).
TEST(TrackerGuessHard, SettlesABoxSetDownBesideTheParkedRobot) {
  const EvalReport r = evaluate("3d", 48);
  EXPECT_GE(Metrics::from(r.by_object.at("guess_hard/box_1")).within_2cm, 0.85);
}

// Seed 47: the depth search for the toy found toy-sized surfaces that were not its colour (a
// box's wall) and placed it there; it may not place it where fewer of its depth-confirmed points
// show its colour than where it is (without that rule: toy 63 % within 2 cm).
TEST(TrackerGuessHard, DepthSearchPlacesTheToyOnlyWhereItsColourIs) {
  const EvalReport r = evaluate("3d", 47);
  EXPECT_GE(Metrics::from(r.by_object.at("guess_hard/toy")).within_2cm, 0.9);
  EXPECT_EQ(r.containment.at("guess_hard").toy_in_correct_box, 1);
}

// Seed 2: the hand carries box_0 23 cm across in eight frames and sets it down. Its track
// arrives tilted by 17 degrees about the camera's viewing direction (the front face turns within
// its own plane, which the depth does not see) and 2-3 cm high, with its Lucas-Kanade points
// slid along the stripes so that each next frame fits that pose again. Once the box stands
// still it must be stood upright and lowered, and its points re-seeded there (box_0 within
// 2 cm: 94.5 %; 75.3 % with neither `upright_prior` nor `settle_reseeds`, 79.0 % upright without
// re-seeding, 84.4 % re-seeded but not upright).
TEST(TrackerGuessHard, StandsABoxSetDownAfterTheShuffleUprightOnTheTable) {
  const EvalReport r = evaluate("3d", 2);
  EXPECT_GE(Metrics::from(r.by_object.at("guess_hard/box_0")).within_2cm, 0.9);
}

// Seed 39: in the shuffle the hand carries box_0 by lid_0 and sets both down; lid_0's track ends
// 5 cm down and 2.5 cm forward, on the box's front face (a thin lid agrees with the depth on any
// plane), and stays there, shown as visible, for the rest of the episode. A lid that started on
// its box must sit on it again when it is that near its seat and the depth supports the seat
// (lid_0 within 2 cm: 97.4 %; 59.5 % without `seat_on_base`, and also without `settle_reseeds`,
// which leaves the box under it 2 cm high).
TEST(TrackerGuessHard, SeatsALidBackOnItsBox) {
  const EvalReport r = evaluate("3d", 39);
  EXPECT_GE(Metrics::from(r.by_object.at("guess_hard/lid_0")).within_2cm, 0.9);
}

}  // namespace
}  // namespace histpol::trackeval
