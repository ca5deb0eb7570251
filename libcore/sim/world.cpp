// World stepping and the interaction rules.
#include "libcore/sim/world.hpp"

#include <cmath>
#include <limits>

#include "libcore/base/error.hpp"

namespace histpol::sim {

const char* kind_name(Kind kind) {
  switch (kind) {
    case Kind::Coaster: return "coaster";
    case Kind::Cup: return "cup";
    case Kind::BigCup: return "big_cup";
    case Kind::Bowl: return "bowl";
    case Kind::Bottle: return "bottle";
    case Kind::LidBox: return "lid_box";
    case Kind::Lid: return "lid";
    case Kind::CandyBin: return "candy_bin";
    case Kind::Shovel: return "shovel";
    case Kind::Toy: return "toy";
    case Kind::Candy: return "candy";
  }
  return "?";
}

Kind kind_from_name(const std::string& name) {
  for (int k = 0; k <= static_cast<int>(Kind::Candy); ++k)
    if (name == kind_name(static_cast<Kind>(k))) return static_cast<Kind>(k);
  throw Error("unknown object kind '" + name + "'", ErrorContext{{}, {}, "kind", {}});
}

const char* event_name(EventType type) {
  switch (type) {
    case EventType::Grasp: return "grasp";
    case EventType::Release: return "release";
    case EventType::Land: return "land";
    case EventType::Pour: return "pour";
    case EventType::Scoop: return "scoop";
    case EventType::Dump: return "dump";
    case EventType::Spill: return "spill";
    case EventType::Stop: return "stop";
  }
  return "?";
}

Shape shape_of(const ObjectSpec& s) {
  Shape sh;
  const auto& d = s.dims;
  switch (s.kind) {
    case Kind::Coaster:
      sh.height = d[1], sh.half_x = sh.half_y = sh.fit_radius = d[0];
      break;
    case Kind::Cup:
    case Kind::BigCup:
      sh.height = d[2], sh.half_x = sh.half_y = d[1], sh.fit_radius = d[0];
      sh.container = true, sh.inner_half = d[1] - d[3];
      sh.rest_z = s.kind == Kind::Cup ? 0.45 * d[2] : d[3];  // cups nest half-way
      sh.graspable = s.kind == Kind::Cup;
      sh.grasp_local = Vec3(0, 0, 0.6 * d[2]);
      sh.grasp_width = 2 * (d[0] + 0.6 * (d[1] - d[0]));
      break;
    case Kind::Bowl:
      sh.height = d[2], sh.half_x = sh.half_y = d[1], sh.fit_radius = d[0];
      sh.container = true, sh.inner_half = d[1] - d[3], sh.rest_z = d[3];
      break;
    case Kind::Bottle:
      sh.height = d[1], sh.half_x = sh.half_y = sh.fit_radius = d[0];
      sh.graspable = true;
      sh.grasp_local = Vec3(0, 0, 0.84 * d[1]);
      sh.grasp_width = 2 * 0.45 * d[0];
      break;
    case Kind::LidBox:
      sh.height = d[1], sh.round = false, sh.half_x = sh.half_y = sh.fit_radius = d[0];
      sh.container = true, sh.inner_half = d[0] - d[2], sh.rest_z = d[2];
      sh.grasp_local = Vec3(0, 0, d[1]);  // where the hand holds it when shuffling
      break;
    case Kind::Lid:
      sh.height = d[1] + d[3], sh.round = false, sh.half_x = sh.half_y = sh.fit_radius = d[0];
      sh.graspable = true, sh.grasp_any_yaw = false;
      sh.grasp_local = Vec3(0, 0, d[1] + 0.5 * d[3]);
      sh.grasp_width = 2 * d[2];
      break;
    case Kind::CandyBin:
      sh.height = d[2], sh.round = false, sh.half_x = d[0], sh.half_y = d[1];
      sh.fit_radius = std::max(d[0], d[1]);
      sh.container = true, sh.inner_half = std::min(d[0], d[1]) - d[3], sh.rest_z = d[3] + 0.02;
      break;
    case Kind::Shovel:
      sh.height = 0.02, sh.round = false, sh.half_x = 0.5 * (d[0] + d[1]), sh.half_y = d[2];
      sh.fit_radius = sh.half_x;
      sh.graspable = true, sh.grasp_any_yaw = false;
      sh.grasp_local = Vec3(0.6 * d[0], 0, 0.012);
      // The handle runs from the blade's back wall (x = 0) to its end (x = d[0]). Grasp points
      // from 0.35 d[0] to 0.85 d[0], with GraspBox's +-2 cm across the palm, keep the fingers on
      // the handle, clear of the wall and the end.
      sh.grasp_half_length = 0.25 * d[0];
      sh.grasp_width = 0.016;
      break;
    case Kind::Toy: {
      const double sz = d[1];
      sh.height = d[0] < 0.5 ? sz * 1.06 : sz;
      sh.half_x = sh.half_y = sh.fit_radius = 0.5 * sz;
      sh.graspable = true;
      sh.grasp_local = Vec3(0, 0, d[0] < 0.5 ? 0.3 * sz : 0.35 * sz);
      sh.grasp_width = d[0] < 0.5 ? sz : (d[0] < 1.5 ? 0.9 * sz : 0.9 * sz);
      sh.grasp_any_yaw = d[0] > 1.5;
      break;
    }
    case Kind::Candy:
      sh.height = 1.4 * d[0], sh.half_x = sh.half_y = sh.fit_radius = d[0];
      break;
  }
  return sh;
}

double finger_alignment(const Pose& tcp, const Pose& T_base_obj) {
  return std::abs(tcp.linear().col(1).dot(T_base_obj.linear().col(1)));
}

double finger_yaw_error_deg(const Pose& tcp, const Pose& T_base_obj) {
  return std::acos(std::min(1.0, finger_alignment(tcp, T_base_obj))) * 180.0 / M_PI;
}

Pose ready_tcp_pose() { return make_pose(Vec3(0.5, 0, 0.17), top_down(0.0)); }

Mat3 top_down(double yaw) { return rot_z(yaw) * rot_y(M_PI); }

World::World() { robot.tcp = ready_tcp_pose(); }

int World::add_object(const ObjectSpec& spec, const Pose& T_base_obj) {
  ObjectState o;
  o.spec = spec;
  o.shape = shape_of(spec);
  o.visual = build_visual(spec);
  o.T_parent_obj = T_base_obj;
  objects_.push_back(std::move(o));
  return num_objects() - 1;
}

int World::find(const std::string& name) const {
  for (int i = 0; i < num_objects(); ++i)
    if (objects_[i].spec.name == name) return i;
  return -1;
}

Pose World::pose(int i) const {
  const ObjectState& o = objects_[i];
  switch (o.parent) {
    case kParentWorld: return o.T_parent_obj;
    case kParentGripper: return robot.tcp * o.T_parent_obj;
    case kParentHand: return hand.pose * o.T_parent_obj;
    default: return pose(o.parent) * o.T_parent_obj;
  }
}

void World::set_parent(int i, int parent) {
  const Pose T = pose(i);
  Pose T_parent = Pose::Identity();
  if (parent == kParentGripper) T_parent = robot.tcp;
  else if (parent == kParentHand) T_parent = hand.pose;
  else if (parent >= 0) T_parent = pose(parent);
  objects_[i].parent = parent;
  objects_[i].T_parent_obj = T_parent.inverse() * T;
}

bool World::is_ancestor(int ancestor, int i) const {
  for (int p = objects_[i].parent; p >= 0; p = objects_[p].parent)
    if (p == ancestor) return true;
  return false;
}

bool World::held_by_gripper(int i) const {
  int p = i;
  while (objects_[p].parent >= 0) p = objects_[p].parent;
  return objects_[p].parent == kParentGripper || objects_[p].parent == kParentHand;
}

double World::support_below(int i, int* support) const {
  return support_height_at(pose(i).translation(), objects_[i].shape.fit_radius, i, support);
}

double World::support_height_at(const Vec3& p, double fit_radius, int i, int* support) const {
  const double bottom = p.z();
  double best = -0.75;
  int best_id = -2;
  if (p.x() >= kTableXMin && p.x() <= kTableXMax && p.y() >= kTableYMin && p.y() <= kTableYMax) {
    best = 0.0;
    best_id = -1;
  }
  for (int j = 0; j < num_objects(); ++j) {
    if (j == i || (i >= 0 && is_ancestor(i, j)) || held_by_gripper(j) || !objects_[j].visible) continue;
    if (objects_[j].falling) continue;
    const Shape& sj = objects_[j].shape;
    const Pose Tj = pose(j);
    const Vec3 local = Tj.inverse() * p;
    const bool over = sj.round ? std::hypot(local.x(), local.y()) <= sj.half_x
                               : std::abs(local.x()) <= sj.half_x && std::abs(local.y()) <= sj.half_y;
    if (!over) continue;
    double h = Tj.translation().z() + sj.height;
    if (sj.container && fit_radius <= sj.inner_half) h = Tj.translation().z() + sj.rest_z;
    if (h <= bottom + 0.02 && h > best) {
      best = h;
      best_id = j;
    }
  }
  if (support) *support = best_id;
  return best;
}

double World::grasp_along_handle(int i) const {
  const ObjectState& o = objects_[i];
  if (o.shape.grasp_half_length <= 0) return 0.0;
  const Pose T_tcp_obj = robot.tcp.inverse() * pose(i);
  const Vec3 centre = T_tcp_obj * o.shape.grasp_local;
  // The handle's axis (local x) in the TCP frame; the TCP origin's foot on it, kept on the segment.
  const Vec3 axis = T_tcp_obj.linear().col(0);
  return std::clamp(-centre.dot(axis), -o.shape.grasp_half_length, o.shape.grasp_half_length);
}

Vec3 World::grasp_point_in_tcp(int i) const {
  const ObjectState& o = objects_[i];
  const Pose T_tcp_obj = robot.tcp.inverse() * pose(i);
  const Vec3 centre = T_tcp_obj * o.shape.grasp_local;
  if (o.shape.grasp_half_length <= 0) return centre;
  return centre + grasp_along_handle(i) * T_tcp_obj.linear().col(0);
}

std::vector<Event> World::step(const Action& action, const HandCommand* hand_cmd, double dt, int frame) {
  std::vector<Event> events;
  step_robot(action, dt, frame, events);
  advance_slide();
  if (hand_cmd) step_hand(*hand_cmd, frame, events);
  settle(dt, frame, events);
  detect_pour_and_scoop(frame, events);
  return events;
}

void World::step_robot(const Action& action, double dt, int frame, std::vector<Event>& events) {
  assisted_grasp_offset_tcp_m.reset();
  // Velocity-limited motion towards the commanded pose, clipped into the workspace.
  Vec3 target = action.tcp.translation().cwiseMax(limits.workspace_min).cwiseMin(limits.workspace_max);
  Vec3 delta = target - robot.tcp.translation();
  const double max_step = limits.max_speed_mps * dt;
  if (delta.norm() > max_step) delta *= max_step / delta.norm();
  Eigen::Quaterniond q_cur(robot.tcp.rotation()), q_tgt(action.tcp.rotation());
  const double angle = q_cur.angularDistance(q_tgt);
  const double max_rot = limits.max_angular_rps * dt;
  const Eigen::Quaterniond q_new = angle > max_rot ? q_cur.slerp(max_rot / angle, q_tgt) : q_tgt;
  robot.tcp = make_pose(robot.tcp.translation() + delta, q_new.normalized().toRotationMatrix());

  const double cmd_w = std::clamp(action.gripper_width_m, 0.0, limits.max_width_m);
  const double max_dw = limits.max_gripper_mps * dt;
  double w = robot.width_m + std::clamp(cmd_w - robot.width_m, -max_dw, max_dw);
  if (robot.held >= 0) {
    const double gw = objects_[robot.held].shape.grasp_width;
    if (cmd_w > gw + 0.004) {
      const int i = robot.held;
      robot.held = -1;
      release(i);
      events.push_back({EventType::Release, i, -1, frame, false});
    } else {
      w = std::max(w, gw);  // the fingers stop on the object
    }
  } else if (w < robot.width_m) {
    // An object between the closing fingers attaches once the gap reaches its width.
    for (int i = 0; i < num_objects(); ++i) {
      const ObjectState& o = objects_[i];
      if (!o.shape.graspable || !o.visible || held_by_gripper(i) || (slide_ && slide_->object == i)) continue;
      const Vec3 grasp_point = grasp_point_in_tcp(i);
      if (!GraspBox::contains(grasp_point, grasp_assist_m)) continue;
      if (!o.shape.grasp_any_yaw && finger_alignment(robot.tcp, pose(i)) < std::cos(kGraspMaxYawErrorDeg * M_PI / 180.0))
        continue;
      if (w > o.shape.grasp_width || robot.width_m < o.shape.grasp_width - kGraspWidthToleranceM) continue;
      if (slip_probability > 0 && slip_rng.uniform() < slip_probability && start_slip(i)) break;  // no draw at 0
      const int former = o.parent;
      w = o.shape.grasp_width;
      objects_[i].falling = false;
      set_parent(i, kParentGripper);
      if (!GraspBox::contains(grasp_point)) {  // only the assist takes it: centre it on the TCP
        objects_[i].T_parent_obj.translation() -= grasp_point;
        assisted_grasp_offset_tcp_m = grasp_point;
      }
      robot.held = i;
      events.push_back({EventType::Grasp, i, former, frame, false});
      break;
    }
  }
  robot.width_m = w;
}

void World::step_hand(const HandCommand& cmd, int frame, std::vector<Event>& events) {
  hand.pose = cmd.pose;
  hand.visible = cmd.visible;
  if (cmd.release && hand.held >= 0) {
    const int i = hand.held;
    hand.held = -1;
    release(i);
    events.push_back({EventType::Release, i, -1, frame, true});
  }
  if (cmd.grab >= 0 && hand.held < 0) {
    const int former = objects_[cmd.grab].parent;
    objects_[cmd.grab].falling = false;
    set_parent(cmd.grab, kParentHand);
    hand.held = cmd.grab;
    events.push_back({EventType::Grasp, cmd.grab, former, frame, true});
  }
}

bool World::start_slip(int i) {
  constexpr double kMinM = 0.030, kMaxM = 0.045;       // out of GraspBox whichever way (20 mm across the palm)
  constexpr double kMaxTurnRad = 25.0 * M_PI / 180.0;
  constexpr double kClearanceM = 0.005;                // from every other object it could hit
  constexpr double kReachMarginM = 0.03;               // inside the TCP box, so it can be taken again
  const ObjectState& o = objects_[i];
  const Vec3 from = pose(i).translation();
  for (int attempt = 0; attempt < 8; ++attempt) {
    // Any direction: squeezed out across the palm, or pushed ahead of the finger that touched first.
    const double yaw = slip_rng.uniform(0.0, 2 * M_PI);
    const double distance = slip_rng.uniform(kMinM, kMaxM);
    const double turn = slip_rng.uniform(-1.0, 1.0) * kMaxTurnRad;
    const Vec3 delta(distance * std::cos(yaw), distance * std::sin(yaw), 0.0);
    const Vec3 to = from + delta;
    if (to.x() < limits.workspace_min.x() + kReachMarginM || to.x() > limits.workspace_max.x() - kReachMarginM ||
        to.y() < limits.workspace_min.y() + kReachMarginM || to.y() > limits.workspace_max.y() - kReachMarginM)
      continue;
    bool clear = true;
    for (int j = 0; j < num_objects() && clear; ++j) {
      const ObjectState& other = objects_[j];
      if (j == i || !other.visible || !other.shape.graspable || held_by_gripper(j)) continue;
      const Vec3 d = pose(j).translation() - to;
      clear = std::hypot(d.x(), d.y()) >= o.shape.fit_radius + other.shape.fit_radius + kClearanceM;
    }
    if (!clear) continue;
    slide_ = Slide{i, delta / kSlipFrames, turn / kSlipFrames, kSlipFrames};
    ++slips;
    return true;
  }
  return false;
}

void World::advance_slide() {
  if (!slide_) return;
  Slide& s = *slide_;
  ObjectState& o = objects_[s.object];
  if (o.parent == kParentGripper || o.parent == kParentHand) {  // taken while still sliding
    slide_.reset();
    return;
  }
  const Pose T = pose(s.object);
  Vec3 p = T.translation() + s.step;
  int support = -1;
  p.z() = support_height_at(p, o.shape.fit_radius, s.object, &support);  // off a coaster, or onto one
  set_parent(s.object, kParentWorld);
  o.T_parent_obj = make_pose(p, rot_z(s.yaw_step) * T.linear());
  if (support >= 0) set_parent(s.object, support);
  if (--s.frames_left <= 0) slide_.reset();
}

void World::release(int i) {
  set_parent(i, kParentWorld);
  ObjectState& o = objects_[i];
  // Released objects settle upright (keeping their heading) and fall onto what is below.
  const Pose T = o.T_parent_obj;
  o.T_parent_obj = make_pose(T.translation(), rot_z(yaw_of(T)));
  o.falling = true;
  o.fall_speed_mps = 0;
  o.pouring = false;
}

void World::settle(double dt, int frame, std::vector<Event>& events) {
  constexpr double kGravity = 9.81;
  for (int i = 0; i < num_objects(); ++i) {
    ObjectState& o = objects_[i];
    if (!o.falling) continue;
    int support = -1;
    const double h = support_below(i, &support);
    o.fall_speed_mps += kGravity * dt;
    double z = o.T_parent_obj.translation().z() - o.fall_speed_mps * dt;
    if (z <= h) {
      z = h;
      o.falling = false;
      o.fall_speed_mps = 0;
    }
    o.T_parent_obj.translation().z() = z;
    if (!o.falling) {
      if (support >= 0) set_parent(i, support);
      events.push_back({EventType::Land, i, support, frame, false});
    }
  }
}

namespace {
// The containers pours and dumps can fill: not the candy bin (scooped from) nor the lid boxes.
bool catches_contents(const ObjectState& o) {
  return o.shape.container && o.spec.kind != Kind::CandyBin && o.spec.kind != Kind::LidBox;
}
}  // namespace

int World::nearest_container(const Vec3& p, int exclude) const {
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (int j = 0; j < num_objects(); ++j) {
    const ObjectState& o = objects_[j];
    if (j == exclude || !catches_contents(o) || held_by_gripper(j)) continue;
    const double d = (pose(j).inverse() * p).head<2>().norm();
    if (d < best_d) {
      best_d = d;
      best = j;
    }
  }
  return best;
}

int World::container_under(const Vec3& p, int exclude) const {
  for (int j = 0; j < num_objects(); ++j) {
    const ObjectState& o = objects_[j];
    if (j == exclude || !catches_contents(o) || held_by_gripper(j)) continue;
    const Pose Tj = pose(j);
    const Vec3 local = Tj.inverse() * p;
    if (std::hypot(local.x(), local.y()) <= o.shape.inner_half && local.z() > 0.5 * o.shape.height)
      return j;
  }
  return -1;
}

ScoopZone scoop_zone(const ObjectState& candy_bin) {
  const auto& d = candy_bin.spec.dims;  // half_x, half_y, height, wall
  return {d[0] - d[3], d[1] - d[3], 0.6 * candy_bin.shape.height};
}

Vec3 shovel_blade_point(const ObjectState& shovel, const Pose& T_base_shovel) {
  return T_base_shovel * Vec3(-0.5 * shovel.spec.dims[1], 0, 0.004);  // mid-blade, just above its floor
}

void World::detect_pour_and_scoop(int frame, std::vector<Event>& events) {
  if (robot.held < 0) return;
  const int i = robot.held;
  ObjectState& o = objects_[i];
  const Pose T = pose(i);
  if (o.spec.kind == Kind::Bottle) {
    const double tilt = tilt_of(T);
    if (!o.pouring && tilt > 100.0 * M_PI / 180.0) {
      o.pouring = true;
      const Vec3 mouth = T * Vec3(0, 0, o.shape.height);
      const int target = container_under(mouth, i);
      if (target >= 0) objects_[target].contents += 1;  // salt: a state change, never drawn
      events.push_back({EventType::Pour, i, target, frame, false, mouth});
    } else if (o.pouring && tilt < 45.0 * M_PI / 180.0) {
      o.pouring = false;
    }
  } else if (o.spec.kind == Kind::Shovel) {
    const Vec3 blade = shovel_blade_point(o, T);
    const double tilt = tilt_of(T);
    if (!o.loaded) {
      for (int j = 0; j < num_objects(); ++j) {
        const ObjectState& b = objects_[j];
        if (b.spec.kind != Kind::CandyBin) continue;
        if (scoop_zone(b).contains(pose(j).inverse() * blade)) {
          o.loaded = o.show_extra = true;
          events.push_back({EventType::Scoop, i, j, frame, false});
          break;
        }
      }
    } else if (tilt > 70.0 * M_PI / 180.0) {
      o.loaded = o.show_extra = false;
      const int target = container_under(blade, i);
      if (target >= 0) objects_[target].contents += 1;  // candies vanish into the bowl
      events.push_back({target >= 0 ? EventType::Dump : EventType::Spill, i, target, frame, false, blade});
    }
  }
}

void World::render_items(std::vector<RenderItem>& items) const {
  items.clear();
  items.push_back({&static_scene_visual(), Pose::Identity(), 0, false});
  for (int i = 0; i < num_objects(); ++i) {
    const ObjectState& o = objects_[i];
    if (!o.visible) continue;
    items.push_back({o.visual.get(), pose(i), static_cast<uint8_t>(i + 1), o.show_extra});
  }
  append_gripper_items(items, robot.tcp, robot.width_m);
  if (hand.visible) items.push_back({&hand_visual(), hand.pose, kHandId, false});
}

void append_gripper_items(std::vector<RenderItem>& items, const Pose& tcp, double width_m) {
  items.push_back({&gripper_body_visual(), tcp, kGripperId, false});
  for (int side = -1; side <= 1; side += 2) {
    const Pose finger = tcp * make_pose(Vec3(0, side * (0.5 * width_m + kFingerHalfThickness), 0));
    items.push_back({&gripper_finger_visual(), finger, kGripperId, false});
  }
}

}  // namespace histpol::sim
