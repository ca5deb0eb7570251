// Plain data types shared by the simulator: poses in the robot base frame, object specs, events.
// Conventions: the robot base frame is the world frame (x forward, y left, z up, table top z=0);
// a Pose7 is xyz (m) + quaternion (w, x, y, z).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>

namespace histpol::sim {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Pose = Eigen::Isometry3d;
using Pose7 = Eigen::Matrix<double, 7, 1>;

inline Mat3 rot_x(double a) { return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix(); }
inline Mat3 rot_y(double a) { return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix(); }
inline Mat3 rot_z(double a) { return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix(); }

inline Pose make_pose(const Vec3& t, const Mat3& R = Mat3::Identity()) {
  Pose p = Pose::Identity();
  p.linear() = R;
  p.translation() = t;
  return p;
}

inline Pose7 to_pose7(const Pose& p) {
  Eigen::Quaterniond q(p.rotation());
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;  // canonical hemisphere keeps recordings deterministic
  Pose7 v;
  v << p.translation(), q.w(), q.x(), q.y(), q.z();
  return v;
}

inline Pose from_pose7(const Pose7& v) {
  Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
  return make_pose(v.head<3>(), q.normalized().toRotationMatrix());
}

// Yaw of a pose's x axis about world z.
inline double yaw_of(const Pose& p) { return std::atan2(p.linear()(1, 0), p.linear()(0, 0)); }
// Angle between a pose's z axis and world z (0 = upright, pi = upside down).
inline double tilt_of(const Pose& p) {
  return std::acos(std::clamp(p.linear()(2, 2), -1.0, 1.0));
}

// Object kinds. Dimensions (ObjectSpec::dims) per kind, all in metres:
//   Coaster  r, height          Cup / BigCup / Bowl  r_bottom, r_top, height, wall
//   Bottle   r_body, height     LidBox   half_size, height, wall
//   Lid      half_size, thickness, knob_half, knob_height
//   CandyBin half_x, half_y, height, wall       Shovel  handle_len, blade_len, blade_half_width
//   Toy      style (0 duck, 1 block, 2 tower), size      Candy  r
enum class Kind : uint8_t { Coaster, Cup, BigCup, Bowl, Bottle, LidBox, Lid, CandyBin, Shovel, Toy, Candy };

const char* kind_name(Kind kind);
Kind kind_from_name(const std::string& name);  // throws histpol::Error

struct ObjectSpec {
  std::string name;            // unique in a scene, e.g. "toy_a", "box_left"
  Kind kind = Kind::Coaster;
  std::array<double, 4> dims{};
  uint32_t color_rgb = 0x808080;  // base colour of the procedural texture
  int texture_style = 0;          // see texture.hpp
  uint32_t texture_seed = 0;      // equal (kind, dims, colour, style, seed) => identical looks
};

// What the world reports while stepping; tasks turn these into decisions.
// Deterministic randomness (std distributions are not portable across standard libraries).
class Rng {
 public:
  // The seed is hashed first: splitmix64 streams of nearby raw states would overlap (seed s + 1
  // would replay seed s shifted by one draw).
  explicit Rng(uint64_t seed);
  uint64_t next();
  double uniform(double lo = 0.0, double hi = 1.0);
  int below(int n);  // 0..n-1
  double normal(double sigma);

 private:
  uint64_t state_;
};

enum class EventType : uint8_t { Grasp, Release, Land, Pour, Scoop, Dump, Spill, Stop };
const char* event_name(EventType type);

struct Event {
  EventType type = EventType::Stop;
  int object = -1;  // the object concerned (grasped, landed, poured)
  int other = -1;   // Grasp: former parent; Land: support (-1 table); Pour/Dump: target container
  int frame = 0;
  bool by_hand = false;  // caused by the simulated human hand (pre-loaded phase)
  Vec3 at = Vec3::Zero();  // Pour / Dump / Spill: where the contents left the tool (world frame)
};

// Ids in rendered id images: 0 static scene (table, floor, wall), 1 + object index, and these.
constexpr uint8_t kGripperId = 254;
constexpr uint8_t kHandId = 253;

}  // namespace histpol::sim
