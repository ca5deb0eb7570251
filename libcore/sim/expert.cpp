// Expert skills: pick, place, pour, scoop, dump, home, as waypoint sequences.
#include "libcore/sim/expert.hpp"

#include <cmath>

#include "libcore/sim/motion.hpp"

namespace histpol::sim {
namespace {

constexpr double kApproachHeight = 0.10;
constexpr double kOpenMargin = 0.03;
// A fumbled pick closes this far beside the grasp point. At 30 mm or more the point is outside
// GraspBox (+-20 mm across the palm, +-15 mm along the fingers) in every direction.
constexpr double kMissMin = 0.030, kMissMax = 0.045;
constexpr double kMissLift = 0.04;  // how far it lifts before it sees the fingers are empty

// The finger gap the expert opens to around an object: its grasp width plus a margin, within the
// gripper's 95 mm.
double open_width(const Shape& shape) { return std::min(0.095, shape.grasp_width + kOpenMargin); }

Pose lifted(const Pose& p, double dz) {
  Pose q = p;
  q.translation().z() += dz;
  return q;
}

// The heading closest to `current` among yaw + k * period.
double nearest_yaw(double yaw, double current, double period) {
  double best = yaw, best_d = 1e9;
  for (int k = -4; k <= 4; ++k) {
    const double y = yaw + k * period;
    const double d = std::abs(std::remainder(y - current, 2 * M_PI));
    if (d < best_d) best_d = d, best = y;
  }
  return std::remainder(best, 2 * M_PI);
}

}  // namespace

Expert::Expert(Task& task, uint64_t seed, ExpertOptions options)
    : task_(task), rng_(seed ^ 0xE4BE57ULL), opts_(options) {
  speed_ = rng_.uniform(opts_.speed_min, opts_.speed_max);
}

Pose Expert::noisy(const Pose& p) {
  Pose q = p;
  q.translation() += Vec3(rng_.normal(opts_.position_noise_m), rng_.normal(opts_.position_noise_m),
                          rng_.normal(opts_.position_noise_m * 0.5));
  q.linear() = rot_z(rng_.normal(opts_.yaw_noise_rad)) * q.linear();
  return q;
}

void Expert::move_to(const Pose& target, double width, double min_s, bool add_noise) {
  const Pose goal = add_noise ? noisy(target) : target;
  const double dist = (goal.translation() - cmd_pose_.translation()).norm();
  const double ang = rotation_angle(cmd_pose_, goal);
  const double v = opts_.nominal_speed_mps * speed_, w = opts_.nominal_angular_rps * speed_;
  const double seconds = std::max({min_s / speed_, dist / v, ang / w});
  Segment s;
  s.from = cmd_pose_;
  s.to = goal;
  s.width_from = cmd_width_;
  s.width_to = width;
  s.steps = std::max(1, static_cast<int>(std::ceil(seconds * opts_.control_hz)));
  segments_.push_back(s);
  cmd_pose_ = goal;
  cmd_width_ = width;
}

void Expert::set_width(double width, double seconds) {
  Segment s;
  s.from = s.to = cmd_pose_;
  s.width_from = cmd_width_;
  s.width_to = width;
  s.steps = std::max(1, static_cast<int>(std::ceil(seconds * opts_.control_hz)));
  segments_.push_back(s);
  cmd_width_ = width;
}

void Expert::wait(double seconds) { set_width(cmd_width_, seconds); }

void Expert::compile(const Skill& sk, const World& w) {
  const double current_yaw = yaw_of(cmd_pose_ * make_pose(Vec3::Zero(), rot_y(M_PI)));
  switch (sk.type) {
    case Skill::Type::Pick: {
      const ObjectState& o = w.object(sk.object);
      const Pose T = w.pose(sk.object);
      double yaw = o.shape.grasp_any_yaw ? current_yaw : nearest_yaw(yaw_of(T), current_yaw, M_PI);
      Vec3 grasp_local = o.shape.grasp_local;
      if (o.shape.grasp_half_length > 0 && opts_.handle_grasp_spread_m > 0)  // no draw otherwise: demos stay as they were
        grasp_local.x() += rng_.uniform(-1.0, 1.0) * std::min(opts_.handle_grasp_spread_m, o.shape.grasp_half_length);
      const Pose grasp = make_pose(T * grasp_local, top_down(yaw));
      const double open = open_width(o.shape);
      Pose approach = lifted(grasp, kApproachHeight);
      if (opts_.approach_offset_m > 0) {  // no draw otherwise: demos stay as they were
        const double r = opts_.approach_offset_m * std::sqrt(rng_.uniform(0.0, 1.0));
        const double angle = rng_.uniform(0.0, 2 * M_PI);
        approach.translation() += Vec3(r * std::cos(angle), r * std::sin(angle), 0);
      }
      const double closed = std::max(0.0, o.shape.grasp_width - 0.01);
      if (opts_.regrasp_probability > 0 && rng_.uniform() < opts_.regrasp_probability) {  // no draw otherwise
        const double r = rng_.uniform(kMissMin, kMissMax), angle = rng_.uniform(0.0, 2 * M_PI);
        Pose miss = grasp;
        miss.translation() += Vec3(r * std::cos(angle), r * std::sin(angle), 0);
        move_to(lifted(miss, kApproachHeight), open, 0.7);
        move_to(miss, open, 0.6, false);
        set_width(closed, 0.4);  // the same closing as a grasp: only what follows tells them apart
        wait(0.1);
        move_to(lifted(miss, kMissLift), cmd_width_, 0.4, false);
        wait(0.2);
        set_width(open, 0.3);
        move_to(lifted(grasp, kMissLift), open, 0.5);
      } else {
        move_to(approach, open, 0.7);
      }
      move_to(grasp, open, 0.6, false);
      set_width(closed, 0.4);
      wait(0.1);
      // The lift and the pause after it are drawn now, in the order they always were, and run
      // by ConfirmGrasp once the fingers have closed, so recordings without slips stay as they were.
      pending_lift_ = noisy(lifted(grasp, 0.12));
      pending_pause_s_ = draw_pause();
      skills_.push_front({Skill::Type::ConfirmGrasp, sk.object, -1, Vec3::Zero()});
      return;
    }
    case Skill::Type::ConfirmGrasp: {
      if (w.held_by_gripper(sk.object) || retries_ >= kMaxRetries) {
        retries_ = 0;
        move_to(pending_lift_, cmd_width_, 0.6, false);
        if (pending_pause_s_ > 0) wait(pending_pause_s_);
      } else {  // it slipped out: lift clear, open over where it was, and take it where it is now
        ++retries_;
        const double open = open_width(w.object(sk.object).shape);
        move_to(lifted(cmd_pose_, kMissLift), cmd_width_, 0.4, false);
        wait(0.2);
        set_width(open, 0.3);
        skills_.push_front({Skill::Type::Pick, sk.object, -1, Vec3::Zero()});
      }
      return;
    }
    case Skill::Type::Place: {
      const ObjectState& o = w.object(sk.object);
      const Pose T = w.pose(sk.object);
      const Pose rel = w.robot.tcp.inverse() * T;  // object in the TCP frame while held
      const Vec3 xy(sk.place_xy.x(), sk.place_xy.y(), 0.5);
      const double h = w.support_height_at(xy, o.shape.fit_radius, sk.object, nullptr);
      const Pose obj_goal = make_pose(Vec3(xy.x(), xy.y(), h + 0.006), rot_z(yaw_of(T)));
      const Pose tcp_goal = obj_goal * rel.inverse();
      const double carry = std::max(kApproachHeight, 0.16 - (tcp_goal.translation().z() - h));
      move_to(lifted(tcp_goal, carry), cmd_width_, 0.7);
      move_to(tcp_goal, cmd_width_, 0.6, false);
      set_width(open_width(o.shape), 0.3);
      wait(0.1);
      move_to(lifted(tcp_goal, kApproachHeight), cmd_width_, 0.6);
      break;
    }
    case Skill::Type::Pour: {
      const ObjectState& o = w.object(sk.object);
      const Pose T = w.pose(sk.object);
      const Pose rel = w.robot.tcp.inverse() * T;
      const Pose target_c = w.pose(sk.target);
      const Vec3 mouth_goal = target_c.translation() + Vec3(0, 0, w.object(sk.target).shape.height + 0.05);
      // Tilt about the horizontal axis perpendicular to the line from bottle to bowl.
      Vec3 dir = target_c.translation() - T.translation();
      dir.z() = 0;
      dir = dir.norm() > 1e-6 ? dir.normalized() : Vec3::UnitX();
      const Vec3 axis = Vec3::UnitZ().cross(dir).normalized();
      const Mat3 R_tilt = Eigen::AngleAxisd(115.0 * M_PI / 180.0, axis).toRotationMatrix() * T.linear();
      const Vec3 p_tilt = mouth_goal - R_tilt * Vec3(0, 0, o.shape.height);
      const Pose tilted = make_pose(p_tilt, R_tilt) * rel.inverse();
      const Pose upright = make_pose(p_tilt, T.linear()) * rel.inverse();
      move_to(upright, cmd_width_, 1.0);
      move_to(tilted, cmd_width_, 1.2, false);
      wait(0.8);
      move_to(upright, cmd_width_, 1.0, false);
      break;
    }
    case Skill::Type::Scoop: {
      const ObjectState& o = w.object(sk.object);
      const Pose T = w.pose(sk.object);
      const Pose rel = w.robot.tcp.inverse() * T;
      const Pose bin = w.pose(sk.target);
      const Vec3 blade_local = shovel_blade_point(o, Pose::Identity());
      const Mat3 R = rot_z(yaw_of(T));
      const Vec3 blade_goal = bin.translation() + Vec3(0, 0, w.object(sk.target).spec.dims[3] + 0.012);
      // Handle raised over the bin wall while the blade digs in, then levelled as it scoops.
      const Mat3 R_dig = Eigen::AngleAxisd(-0.5, R.col(1)).toRotationMatrix() * R;
      const Pose in_bin = make_pose(blade_goal - R_dig * blade_local, R_dig) * rel.inverse();
      const Mat3 R_up = Eigen::AngleAxisd(-0.25, R.col(1)).toRotationMatrix() * R;
      const Vec3 drag = blade_goal - 0.03 * R.col(0);
      const Pose scooped = make_pose(drag - R_up * blade_local + Vec3(0, 0, 0.01), R_up) * rel.inverse();
      move_to(lifted(in_bin, 0.12), cmd_width_, 0.8);
      move_to(in_bin, cmd_width_, 0.6, false);
      move_to(scooped, cmd_width_, 0.6, false);
      move_to(lifted(scooped, 0.12), cmd_width_, 0.6);
      break;
    }
    case Skill::Type::Dump: {
      const ObjectState& o = w.object(sk.object);
      const Pose T = w.pose(sk.object);
      const Pose rel = w.robot.tcp.inverse() * T;
      const Vec3 blade_local = shovel_blade_point(o, Pose::Identity());
      const Mat3 R = rot_z(yaw_of(T));
      const Vec3 blade_goal = w.pose(sk.target).translation() + Vec3(0, 0, w.object(sk.target).shape.height + 0.05);
      const Pose level = make_pose(blade_goal - R * blade_local, R) * rel.inverse();
      // Roll about the handle to 83 degrees: past the world's 70-degree dump threshold with margin.
      const Mat3 R_roll = Eigen::AngleAxisd(1.45, R.col(0)).toRotationMatrix() * R;
      const Pose rolled = make_pose(blade_goal - R_roll * blade_local, R_roll) * rel.inverse();
      move_to(level, cmd_width_, 0.8);
      move_to(rolled, cmd_width_, 0.8, false);
      wait(0.3);
      move_to(level, cmd_width_, 0.8, false);
      break;
    }
    case Skill::Type::Home:
      move_to(ready_tcp_pose(), 0.08, 1.0);
      break;
    case Skill::Type::Stop:
      wait(0.3);
      stopping_ = true;
      break;
  }
  if (sk.type != Skill::Type::Stop) {
    const double pause_s = draw_pause();
    if (pause_s > 0) wait(pause_s);
  }
}

double Expert::draw_pause() {
  return rng_.uniform() < opts_.pause_probability ? rng_.uniform(0.1, opts_.max_pause_s) : 0.0;
}

void Expert::next_skill(const World& w) {
  while (skills_.empty() && !stopping_) {
    std::optional<Phase> ph = task_.phase(phase_++, w, rng_);
    if (!ph || ph->options.empty()) {
      skills_.push_back({Skill::Type::Home, -1, -1, Vec3::Zero()});
      skills_.push_back({Skill::Type::Stop, -1, -1, Vec3::Zero()});
      break;
    }
    size_t pick = 0;
    if (opts_.random_decisions && ph->options.size() > 1)
      pick = static_cast<size_t>(rng_.below(static_cast<int>(ph->options.size())));
    if (ph->decision > 0) choices_.push_back(ph->options[pick].label);
    for (const Skill& s : ph->options[pick].skills) skills_.push_back(s);
  }
  if (skills_.empty()) return;
  const Skill sk = skills_.front();
  skills_.pop_front();
  compile(sk, w);
}

Action Expert::act(const World& w) {
  if (!started_) {
    cmd_pose_ = w.robot.tcp;
    cmd_width_ = w.robot.width_m;
    started_ = true;
  }
  while (segments_.empty() && !finished_) {
    if (stopping_ && skills_.empty()) {
      finished_ = true;
      break;
    }
    next_skill(w);
  }
  Action a;
  if (segments_.empty()) {
    a.tcp = cmd_pose_;
    a.gripper_width_m = cmd_width_;
    a.stop = true;
    return a;
  }
  Segment& s = segments_.front();
  ++s.done;
  const double phase = min_jerk(static_cast<double>(s.done) / s.steps);
  a.tcp = interpolate(s.from, s.to, phase);
  a.gripper_width_m = s.width_from + phase * (s.width_to - s.width_from);
  // Operator drift: it decays while the gripper holds still so grasps and waits stay exact.
  const double dt = 1.0 / opts_.control_hz;
  const bool moving = (s.to.translation() - s.from.translation()).norm() > 1e-6;
  const double decay = std::exp(-dt / opts_.tremor_time_s);
  const double kick = opts_.tremor_m * std::sqrt(1.0 - decay * decay);
  tremor_ *= moving ? decay : 0.5;
  if (moving) tremor_ += Vec3(rng_.normal(kick), rng_.normal(kick), rng_.normal(kick));
  a.tcp.translation() += tremor_ * std::sin(M_PI * phase);  // zero at the segment's ends
  if (s.done >= s.steps) segments_.pop_front();
  if (segments_.empty() && stopping_ && skills_.empty()) {
    finished_ = true;
    a.stop = true;
  }
  return a;
}

}  // namespace histpol::sim
