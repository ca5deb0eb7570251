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

struct Metrics {
  int trials = 0;
  double sr = 0;                       // successful trials / trials
  double da = 0;                       // correct decisions / decisions made
  double al = 0;                       // mean number of leading correct decisions
  std::vector<double> accumulated_sr;  // [k-1]: trials with D1..Dk all correct / trials
  int decisions_made = 0, decisions_correct = 0;
};

Metrics compute_metrics(const std::vector<TrialResult>& trials);

// DA of a policy that picks uniformly among `options_per_decision[k]` options at each Dk (one of
// them right) and whose trial ends at the first wrong choice: E[correct] / E[made].
double chance_decision_accuracy(const std::vector<int>& options_per_decision);

}  // namespace histpol::sim
