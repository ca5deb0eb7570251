// The 6D rotation representation (Zhou et al. 2019) as pytorch3d's matrix_to_rotation_6d writes
// it and RISE uses for actions: the first two ROWS of R, flattened. Decoding re-orthonormalises
// with Gram-Schmidt, so any network output maps to a rotation.
#pragma once

#include <Eigen/Core>

namespace histpol::dataset {

Eigen::Matrix<double, 6, 1> rotation_to_6d(const Eigen::Matrix3d& R);
Eigen::Matrix3d rotation_from_6d(const Eigen::Matrix<double, 6, 1>& r6);

// Action / proprioception vector: xyz (3) + rotation-6D (6) + gripper width (1), base frame.
constexpr int kActionDim = 10;
Eigen::Matrix<double, kActionDim, 1> pose_to_action(const Eigen::Matrix4d& T_base_tcp, double gripper_width_m);

}  // namespace histpol::dataset
