// Robust rigid motion between two point sets (Ceres, Huber or Cauchy loss): the per-object
// motion model of the 3D tracker.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace histpol::perception {

struct RigidFitOptions {
  enum class Loss { kHuber, kCauchy } loss = Loss::kHuber;
  double loss_scale_m = 0.01;   // residuals beyond ~1 cm are down-weighted
  int max_iterations = 20;
};

struct RigidFitSummary {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();  // maps `model` points onto `observed`
  double final_cost = 0;
  int iterations = 0;
  bool converged = false;
};

// Finds T minimising sum_i rho(|T * model_i - observed_i|^2), starting from `initial`.
RigidFitSummary fit_rigid(const std::vector<Eigen::Vector3d>& model, const std::vector<Eigen::Vector3d>& observed,
                          const Eigen::Matrix4d& initial, const RigidFitOptions& options = {});

// Closed-form least-squares fit (Kabsch / Umeyama without scale); needs >= 3 points.
Eigen::Matrix4d kabsch(const std::vector<Eigen::Vector3d>& model, const std::vector<Eigen::Vector3d>& observed);

}  // namespace histpol::perception
