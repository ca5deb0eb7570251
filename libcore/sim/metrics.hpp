// The paper's evaluation metrics (Sec. IV-A, Tab. I and II), defined in docs/metrics.md:
// SR (success rate), DA (decision accuracy), AL (average length: decision stages reached) and
// the accumulated SR per decision point.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "libcore/sim/task.hpp"

namespace histpol::sim {

// One closing of the empty gripper (frames in a row whose finger gap shrinks) that took an object
// or narrowed past the width of the graspable object that came nearest during it (narrower
// closings pre-shape the hand). Where that object's grasp point was in the TCP frame (the frame
// of GraspBox), at the frame of the closing where it was nearest, or where it attached.
// A diagnostic of execution, not a metric of the paper (docs/metrics.md, "Grasp attempts").
struct GraspAttempt {
  int frame = 0;                     // robot frame the closing started
  int object = -1;                   // the nearest graspable object (-1: there was none)
  std::string object_name;
  Vec3 offset_tcp_m = Vec3::Zero();  // its grasp point in the TCP frame
  Vec3 offset_base_m = Vec3::Zero(); // the same vector (TCP to grasp point) in base axes: table directions
  double yaw_error_deg = 0;          // fingers against its axis (0 for round grasps)
  double along_handle_m = 0;         // a handle's: where along it, from its middle (World::grasp_along_handle)
  bool grasped = false;
  bool assisted = false;             // grasped only because of the grasp assist (SimOptions::grasp_assist_m)
};

// One emptying of a held tool: the salt bottle's pour, the shovel's dump. Where the contents left
// it (the bottle's mouth, the shovel's blade), against the open container nearest to that point.
// A pour that misses still counts as a pour for the task's judge, so a trial can make every
// decision right and fail here (docs/metrics.md, "Pours").
struct PourRecord {
  int frame = 0;
  std::string tool;                 // the held object's name
  bool caught = false;              // the contents went into a container
  std::string container;            // the nearest container's name ("" when the scene has none)
  Vec3 offset_m = Vec3::Zero();     // spout - that container's rim centre (world axes; z above the rim)
  double opening_radius_m = 0;      // its opening: a spout farther from the axis misses
};

// Where an object the robot let go came to rest: on what, and how far from the nearest object
// standing on the table (a coaster, a box, a bowl). A toy that landed on the table 25 mm from a
// coaster's centre missed that coaster; one 150 mm from every coaster was put nowhere near one
// (docs/metrics.md, "Placements").
struct PlacementRecord {
  int frame = 0;
  std::string object;
  std::string support;           // "table", or the object it landed on
  std::string nearest;           // the nearest other object standing on the table ("" if none)
  Vec3 offset_m = Vec3::Zero();  // the object's origin minus the nearest's, world axes (z = 0)
};

// One dip of the held, empty shovel's blade into a candy bin: from when it came down past the
// bin's rim, within 30 mm of its walls, to when it left. Where the blade was, in the bin's frame,
// when it loaded or, if it never did, at its lowest; `zone` is where it would have loaded
// (docs/metrics.md, "Scoops").
struct DipRecord {
  int frame = 0;                  // robot frame the dip began
  bool loaded = false;
  Vec3 blade_m = Vec3::Zero();    // bin frame: origin at the bin's bottom centre
  Vec3 zone_m = Vec3::Zero();     // ScoopZone half_x, half_y, max_z
};

// Where an object stood when the robot's phase began (after any pre-loaded frames): the layout a
// trial's decisions were made on, so a report can be read against the scene without re-recording it.
struct ObjectPlacement {
  std::string name;
  Vec3 position_m = Vec3::Zero();  // object frame origin, base frame
};

struct TrialResult {
  int num_decisions = 0;                 // n of D1..Dn for the task
  std::vector<DecisionRecord> decisions;  // in order; scoring stops at the first wrong one
  bool success = false;
  std::vector<GraspAttempt> grasp_attempts;
  std::vector<PourRecord> pours;
  std::vector<PlacementRecord> placements;
  std::vector<DipRecord> dips;
  bool timed_out = false;  // the time limit ended it while the robot still acted: no final stop was judged
  std::vector<ObjectPlacement> objects_at_start;  // every object, in the world's order
};

// Pours and dumps over trials: how many the containers caught, and where the spout was.
struct PourSummary {
  int pours = 0, caught = 0;
  std::map<std::string, int> caught_by;  // catches per container: a distractor may catch a pour
  int trials_without_pour = 0;
  Vec3 mean_offset_mm = Vec3::Zero();  // over pours with a container in the scene
  Vec3 sd_offset_mm = Vec3::Zero();    // population standard deviation per axis
  double mean_miss_distance_mm = 0;    // misses: horizontal distance of the spout beyond the opening's edge
};
PourSummary summarize_pours(const std::vector<std::vector<PourRecord>>& pours_per_trial);

// Grasp attempts over trials. The first attempt of a trial measures the reach (later ones follow a
// miss, often in the air); its offsets' mean is a bias, their spread the policy's precision.
struct GraspSummary {
  int attempts = 0, grasped = 0;
  int trials_without_attempt = 0;
  int first_attempts = 0, first_grasped = 0;   // one per trial that made an attempt
  int assisted = 0, first_assisted = 0;        // grasps, and first grasps, only the grasp assist took
  Vec3 first_mean_offset_mm = Vec3::Zero();    // TCP frame, over first attempts with an object
  Vec3 first_sd_offset_mm = Vec3::Zero();      // population standard deviation per axis
  // First attempts that missed, by the bound they missed (one may miss several).
  int first_out_x = 0, first_out_y = 0, first_out_z = 0, first_out_yaw = 0;
};
GraspSummary summarize_grasps(const std::vector<std::vector<GraspAttempt>>& attempts_per_trial);

// Placements over trials: where released objects landed, and how far from the nearest table
// object those that landed on the table were.
struct PlacementSummary {
  int placements = 0, on_table = 0;
  std::map<std::string, int> landed_on;  // support name -> placements
  double table_mean_distance_mm = 0, table_sd_distance_mm = 0;  // horizontal, to the nearest table object
};
PlacementSummary summarize_placements(const std::vector<std::vector<PlacementRecord>>& placements_per_trial);

// Dips over trials: how many loaded, where the blade was in those that did not, and which bound
// of the ScoopZone each of those missed (one may miss several).
struct DipSummary {
  int dips = 0, loaded = 0;
  int trials_with_dip = 0;
  Vec3 missed_mean_blade_mm = Vec3::Zero(), missed_sd_blade_mm = Vec3::Zero();
  int out_x = 0, out_y = 0, out_z = 0;
};
DipSummary summarize_dips(const std::vector<std::vector<DipRecord>>& dips_per_trial);

struct Metrics {
  int trials = 0;
  double sr = 0;                       // successful trials / trials
  double da = 0;                       // correct decisions / decisions made
  double al = 0;                       // mean number of leading correct decisions
  std::vector<double> accumulated_sr;  // [k-1]: trials with D1..Dk all correct / trials
  int decisions_made = 0, decisions_correct = 0;
};

Metrics compute_metrics(const std::vector<TrialResult>& trials);

// What the decision metrics read of one trial.
struct TrialDecisions {
  int num_decisions = 0;
  std::vector<DecisionRecord> decisions;
  bool timed_out = false;
};
// One decision point Dk over trials, scored as compute_metrics scores it (up to and including
// a trial's first wrong decision): how many trials made it, how many right, what the wrong ones
// chose, and how many trials the clock ended while Dk was pending (docs/metrics.md, "Decisions
// per point").
struct DecisionPointTally {
  int made = 0, correct = 0;
  std::map<std::string, int> wrong_choices;  // choice -> trials
  int pending_at_time_out = 0;
};
struct DecisionSummary {
  std::vector<DecisionPointTally> points;  // [k-1]: Dk, for k up to the task's decision count
  int made = 0, correct = 0;               // the sums, equal to Metrics::decisions_made / _correct
  int pending_at_time_out = 0;
  // DA with each decision a time-out left pending counted wrong: correct / (made + pending).
  // metrics.md leaves those decisions unreached; this is the stricter reading beside it.
  double da_time_outs_wrong() const;
};
DecisionSummary summarize_decisions(const std::vector<TrialDecisions>& trials);

// DA of a policy that picks uniformly among `options_per_decision[k]` options at each Dk (one of
// them right) and whose trial ends at the first wrong choice: E[correct] / E[made].
double chance_decision_accuracy(const std::vector<int>& options_per_decision);

}  // namespace histpol::sim
