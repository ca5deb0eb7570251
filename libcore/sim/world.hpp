// The deterministic kinematic tabletop: objects in a parent tree (world, gripper, hand, or another
// object), a TCP-commanded parallel-jaw gripper under velocity limits, a scripted human hand, and
// the interaction rules (attach between closing fingers, drop onto the support below,
// containment, pouring and scooping as state changes).
#pragma once

#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "libcore/sim/mesh.hpp"
#include "libcore/sim/renderer.hpp"
#include "libcore/sim/types.hpp"

namespace histpol::sim {

// Physical properties derived from an ObjectSpec (local frame: origin at the bottom centre).
struct Shape {
  double height = 0;
  bool round = true;          // footprint is a disc of radius half_x, else a half_x x half_y box
  double half_x = 0, half_y = 0;
  double fit_radius = 0;      // how wide the object is when it has to fit into a container
  bool container = false;     // objects that fit fall inside, down to rest_z
  double inner_half = 0;      // opening: things with fit_radius <= inner_half fall in
  double rest_z = 0;          // where contents rest, local z
  bool graspable = false;
  Vec3 grasp_local = Vec3::Zero();
  // A handle: the fingers may hold it anywhere within this of grasp_local along local x, as a
  // parallel gripper takes a bar at any point of its length (0: one grasp point).
  double grasp_half_length = 0;
  double grasp_width = 0;     // finger gap when holding it
  bool grasp_any_yaw = true;  // round grasps; else the fingers close along local y
};
Shape shape_of(const ObjectSpec& spec);

constexpr int kParentWorld = -1;
constexpr int kParentGripper = -2;
constexpr int kParentHand = -3;

struct ObjectState {
  ObjectSpec spec;
  Shape shape;
  std::shared_ptr<const Visual> visual;
  int parent = kParentWorld;
  Pose T_parent_obj = Pose::Identity();
  bool visible = true;
  bool show_extra = false;  // shovel: candies in the blade
  bool falling = false;
  double fall_speed_mps = 0;
  // Task state that the camera cannot see (salt in the bowl, candies poured in).
  int contents = 0;
  bool loaded = false;    // shovel carries candies
  bool pouring = false;   // bottle is tilted past the pour angle
};

// TCP pose (z out of the tool) and finger gap.
struct RobotState {
  Pose tcp = Pose::Identity();
  double width_m = 0.08;
  int held = -1;
};

struct HandState {
  Pose pose = Pose::Identity();  // grasp frame of hand_visual()
  bool visible = false;
  int held = -1;
};

// A robot command: absolute target TCP pose and finger gap. `stop` ends the episode.
struct Action {
  Pose tcp = Pose::Identity();
  double gripper_width_m = 0.08;
  bool stop = false;
};

// One frame of the scripted hand: where it is, and whether it grabs or lets go this frame.
struct HandCommand {
  Pose pose = Pose::Identity();
  bool visible = true;
  int grab = -1;
  bool release = false;
};

struct Limits {
  double max_speed_mps = 0.40;
  double max_angular_rps = 3.0;
  double max_gripper_mps = 0.25;
  double max_width_m = 0.095;             // Dahuan AG-95
  Vec3 workspace_min{0.15, -0.45, 0.004};  // the TCP is clipped into this box
  Vec3 workspace_max{0.85, 0.45, 0.50};
};

// Render items of the gripper (body and both fingers) at this TCP pose and finger gap.
void append_gripper_items(std::vector<RenderItem>& items, const Pose& tcp, double width_m);

// RISE's ready pose: [0.5, 0, 0.17], quaternion (w,x,y,z) = (0, 0, 1, 0), i.e. tool pointing down.
// Where an object's grasp point must lie, in the TCP frame, for the closing fingers to take it
// (x across the palm, y along the finger axis, z out of the tool).
struct GraspBox {
  static constexpr double kHalfX = 0.02, kHalfY = 0.015, kZMin = -0.04, kZMax = 0.02;
  // `margin` widens the box on every side (World::grasp_assist_m).
  static bool contains(const Vec3& p, double margin = 0.0) {
    return std::abs(p.x()) <= kHalfX + margin && std::abs(p.y()) <= kHalfY + margin && p.z() >= kZMin - margin &&
           p.z() <= kZMax + margin;
  }
};
// Fingers must close across a non-round object's local y axis within this angle.
constexpr double kGraspMaxYawErrorDeg = 25.0;
// A closing takes an object in the step its gap reaches the object's grasp width, from a gap at
// most this much narrower: fingers already well inside that width close on nothing.
constexpr double kGraspWidthToleranceM = 0.002;
// |cos| of the angle between the fingers' closing axis (TCP y) and the object's local y axis.
double finger_alignment(const Pose& tcp, const Pose& T_base_obj);
// That angle folded to [0, 90] degrees (the fingers are symmetric).
double finger_yaw_error_deg(const Pose& tcp, const Pose& T_base_obj);

// Where a shovel's blade loads candies from a candy bin, in the bin's frame: inside its walls and
// below 60 % of its height (World::detect_pour_and_scoop).
struct ScoopZone {
  double half_x = 0, half_y = 0, max_z = 0;
  bool contains(const Vec3& local) const {
    return std::abs(local.x()) < half_x && std::abs(local.y()) < half_y && local.z() < max_z;
  }
};
ScoopZone scoop_zone(const ObjectState& candy_bin);
// The point of a shovel's blade that must enter the ScoopZone, in the base frame.
Vec3 shovel_blade_point(const ObjectState& shovel, const Pose& T_base_shovel);

Pose ready_tcp_pose();
// A top-down TCP orientation whose fingers close along world direction (-sin yaw, cos yaw, 0).
Mat3 top_down(double yaw);

class World {
 public:
  World();

  int add_object(const ObjectSpec& spec, const Pose& T_base_obj);
  int find(const std::string& name) const;  // -1 if absent
  const ObjectState& object(int i) const { return objects_[i]; }
  ObjectState& object(int i) { return objects_[i]; }
  int num_objects() const { return static_cast<int>(objects_.size()); }

  Pose pose(int i) const;  // base frame
  // Re-parents `i` keeping its base-frame pose.
  void set_parent(int i, int parent);
  bool held_by_gripper(int i) const;  // `i` or an ancestor is in the gripper
  bool is_ancestor(int ancestor, int i) const;
  // Where a released object would come to rest: support height (base z) and support object
  // (-1 = table, -2 = floor).
  double support_below(int i, int* support) const;
  // The same for an object of `fit_radius` whose bottom centre is at `p` (ignoring `exclude`).
  double support_height_at(const Vec3& p, double fit_radius, int exclude, int* support) const;
  // The object `i` rests on (its parent), or -1 for the table.
  int support_of(int i) const { return objects_[i].parent >= 0 ? objects_[i].parent : -1; }
  // Where the fingers would take `i`, in the TCP frame: its grasp point, or for a handle the point
  // of its grasp segment nearest the TCP. GraspBox bounds this point.
  Vec3 grasp_point_in_tcp(int i) const;
  // For a handle, where along it (local x, from grasp_local) that point is: the grasp's offset
  // from the handle's middle, which carries whatever the object does (the shovel's blade). 0 for
  // objects with one grasp point.
  double grasp_along_handle(int i) const;

  RobotState robot;
  HandState hand;
  Limits limits;
  // A diagnostic, never the benchmark (histpol deploy --grasp-assist-mm): a closing also takes an
  // object whose grasp point is up to this far outside GraspBox, and centres it between the
  // fingers, so that a task's later decisions can be scored apart from the grasp's precision.
  // 0 (the default): the real grasp.
  double grasp_assist_m = 0;
  // Where the grasp point was in the TCP frame when the last step's grasp needed the assist
  // (before it was centred); empty when that step's grasp, if any, did not.
  std::optional<Vec3> assisted_grasp_offset_tcp_m;
  // Missed grasps (histpol sim record / deploy --slip-probability): with this probability a
  // closing that would take an object squeezes it out from between the fingers instead, as an
  // object held off its centre squirts away or one finger touching first pushes it ahead. It
  // slides 30-45 mm in any horizontal direction and turns up to 25 degrees over kSlipFrames
  // steps, onto whatever is under it there, and the fingers close on nothing. The expert sees
  // the empty fingers and takes it again (expert.hpp), so a recording shows a retry in which
  // every command is the right one for what the cameras see; at deployment it tests whether a
  // policy does the same. 0 (the default): no draw, no slip.
  double slip_probability = 0;
  Rng slip_rng{0};
  int slips = 0;  // closings that slipped so far
  static constexpr int kSlipFrames = 3;

  // Advances one control period: robot towards `action`, hand by `hand_cmd`, then falls and
  // pour / scoop detection. Returns what happened.
  std::vector<Event> step(const Action& action, const HandCommand* hand_cmd, double dt, int frame);

  void render_items(std::vector<RenderItem>& items) const;

  // The open container (the kinds that catch salt and candies) whose opening's axis is nearest
  // to p horizontally, other than `exclude` and what the gripper holds; -1 when there is none.
  int nearest_container(const Vec3& p, int exclude) const;

 private:
  void step_robot(const Action& action, double dt, int frame, std::vector<Event>& events);
  void step_hand(const HandCommand& cmd, int frame, std::vector<Event>& events);
  void release(int i);
  void settle(double dt, int frame, std::vector<Event>& events);
  void detect_pour_and_scoop(int frame, std::vector<Event>& events);
  int container_under(const Vec3& p, int exclude) const;
  // Starts object i's slip out of the closing fingers; false (and no slip) when each of eight
  // draws would push it into another object or out of the TCP's reach.
  bool start_slip(int i);
  void advance_slide();

  std::vector<ObjectState> objects_;
  double prev_width_m_ = 0.08;
  struct Slide {
    int object = -1;
    Vec3 step = Vec3::Zero();  // per frame, base frame, horizontal
    double yaw_step = 0;
    int frames_left = 0;
  };
  std::optional<Slide> slide_;
};

}  // namespace histpol::sim
