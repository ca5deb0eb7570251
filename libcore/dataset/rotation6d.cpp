// Rotation-6D encode/decode.
#include "libcore/dataset/rotation6d.hpp"

#include <Eigen/Geometry>

namespace histpol::dataset {

Eigen::Matrix<double, 6, 1> rotation_to_6d(const Eigen::Matrix3d& R) {
  Eigen::Matrix<double, 6, 1> r;
  r << R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2);
  return r;
}

Eigen::Matrix3d rotation_from_6d(const Eigen::Matrix<double, 6, 1>& r6) {
  // pytorch3d rotation_6d_to_matrix: b1 = normalize(a1), b2 = normalize(a2 - (b1.a2) b1), b3 = b1 x b2; rows.
  const Eigen::Vector3d a1 = r6.head<3>(), a2 = r6.tail<3>();
  const Eigen::Vector3d b1 = a1.normalized();
  const Eigen::Vector3d b2 = (a2 - b1.dot(a2) * b1).normalized();
  const Eigen::Vector3d b3 = b1.cross(b2);
  Eigen::Matrix3d R;
  R.row(0) = b1;
  R.row(1) = b2;
  R.row(2) = b3;
  return R;
}

Eigen::Matrix<double, kActionDim, 1> pose_to_action(const Eigen::Matrix4d& T, double width) {
  Eigen::Matrix<double, kActionDim, 1> a;
  a.head<3>() = T.topRightCorner<3, 1>();
  a.segment<6>(3) = rotation_to_6d(T.topLeftCorner<3, 3>());
  a[9] = width;
  return a;
}

}  // namespace histpol::dataset
