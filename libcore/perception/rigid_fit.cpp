// Ceres point-to-point alignment with angle-axis rotation parameters.
#include "libcore/perception/rigid_fit.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace histpol::perception {
namespace {

struct PointResidual {
  PointResidual(const Eigen::Vector3d& model, const Eigen::Vector3d& observed) : m(model), o(observed) {}
  template <typename T>
  bool operator()(const T* const rotation, const T* const translation, T* residual) const {
    const T p[3] = {T(m.x()), T(m.y()), T(m.z())};
    T q[3];
    ceres::AngleAxisRotatePoint(rotation, p, q);
    for (int k = 0; k < 3; ++k) residual[k] = q[k] + translation[k] - T(o[k]);
    return true;
  }
  Eigen::Vector3d m, o;
};

}  // namespace

Eigen::Matrix4d kabsch(const std::vector<Eigen::Vector3d>& model, const std::vector<Eigen::Vector3d>& observed) {
  const size_t n = model.size();
  Eigen::Vector3d cm = Eigen::Vector3d::Zero(), co = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) cm += model[i], co += observed[i];
  cm /= static_cast<double>(n);
  co /= static_cast<double>(n);
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < n; ++i) H += (model[i] - cm) * (observed[i] - co).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1;
  const Eigen::Matrix3d R = svd.matrixV() * D * svd.matrixU().transpose();
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = co - R * cm;
  return T;
}

RigidFitSummary fit_rigid(const std::vector<Eigen::Vector3d>& model, const std::vector<Eigen::Vector3d>& observed,
                          const Eigen::Matrix4d& initial, const RigidFitOptions& options) {
  RigidFitSummary out;
  Eigen::Matrix3d R0 = initial.topLeftCorner<3, 3>();
  double rotation[3], translation[3] = {initial(0, 3), initial(1, 3), initial(2, 3)};
  const double* R0_data = R0.data();
  ceres::RotationMatrixToAngleAxis(ceres::ColumnMajorAdapter3x3(R0_data), rotation);
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::unique_ptr<ceres::LossFunction> loss;
  if (options.loss == RigidFitOptions::Loss::kHuber) loss = std::make_unique<ceres::HuberLoss>(options.loss_scale_m);
  else loss = std::make_unique<ceres::CauchyLoss>(options.loss_scale_m);
  for (size_t i = 0; i < model.size(); ++i)
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PointResidual, 3, 3, 3>(new PointResidual(model[i], observed[i])),
                             loss.get(), rotation, translation);
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = options.max_iterations;
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  Eigen::Matrix3d R;
  ceres::AngleAxisToRotationMatrix(rotation, ceres::ColumnMajorAdapter3x3(R.data()));
  out.T.topLeftCorner<3, 3>() = R;
  out.T.topRightCorner<3, 1>() = Eigen::Vector3d(translation[0], translation[1], translation[2]);
  out.final_cost = summary.final_cost;
  out.iterations = static_cast<int>(summary.iterations.size());
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  return out;
}

}  // namespace histpol::perception
