// Conversions between Pose7 (xyz + wxyz) and homogeneous matrices.
#include "libcore/base/pose.hpp"

namespace histpol {

Eigen::Matrix4d pose7_to_matrix(const Pose7& pose) {
  Eigen::Quaterniond q(pose[3], pose[4], pose[5], pose[6]);
  q.normalize();
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = q.toRotationMatrix();
  T.topRightCorner<3, 1>() = pose.head<3>();
  return T;
}

Pose7 matrix_to_pose7(const Eigen::Matrix4d& T) {
  Eigen::Quaterniond q(Eigen::Matrix3d(T.topLeftCorner<3, 3>()));
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  Pose7 p;
  p << T(0, 3), T(1, 3), T(2, 3), q.w(), q.x(), q.y(), q.z();
  return p;
}

Eigen::Matrix4d rigid_inverse(const Eigen::Matrix4d& T) {
  Eigen::Matrix4d inv = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d Rt = T.topLeftCorner<3, 3>().transpose();
  inv.topLeftCorner<3, 3>() = Rt;
  inv.topRightCorner<3, 1>() = -Rt * T.topRightCorner<3, 1>();
  return inv;
}

}  // namespace histpol
