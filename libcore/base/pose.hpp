// Pose conventions, fixed once for all of histpol:
//   - a Pose7 is xyz (metres) followed by a unit quaternion in (w, x, y, z) order;
//   - T_a_b is a 4x4 rigid transform mapping coordinates in frame b into frame a
//     (so T_base_cam maps camera points into the robot base frame).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace histpol {

using Pose7 = Eigen::Matrix<double, 7, 1>;

Eigen::Matrix4d pose7_to_matrix(const Pose7& pose);  // normalises the quaternion
Pose7 matrix_to_pose7(const Eigen::Matrix4d& T);     // canonical sign: w >= 0
Eigen::Matrix4d rigid_inverse(const Eigen::Matrix4d& T);
inline double quaternion_norm(const Pose7& pose) { return pose.tail<4>().norm(); }

// Quaternions farther than this from unit norm are rejected as corrupt data.
constexpr double kUnitQuaternionTolerance = 1e-3;

}  // namespace histpol
