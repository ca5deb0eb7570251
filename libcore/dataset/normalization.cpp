// Normalisation maps and their JSON form.
#include "libcore/dataset/normalization.hpp"

#include <algorithm>
#include <cmath>

namespace histpol::dataset {

Eigen::Vector3d Normalization::normalize_position(const Eigen::Vector3d& p) const {
  return ((p - trans_min).array() / (trans_max - trans_min).array() * 2 - 1).matrix();
}

void Normalization::normalize_action(double* a) const {
  const Eigen::Vector3d xyz = normalize_position(Eigen::Vector3d(a[0], a[1], a[2]));
  for (int i = 0; i < 3; ++i) a[i] = xyz[i];
  a[9] = a[9] / max_gripper_width_m * 2 - 1;
}

namespace {
// One normalised workspace coordinate back to metres along axis i.
double denormalize_coordinate(const Normalization& n, int i, double v) { return (v + 1) / 2 * (n.trans_max[i] - n.trans_min[i]) + n.trans_min[i]; }
}  // namespace

Eigen::Vector3d Normalization::denormalize_position(const Eigen::Vector3d& p) const {
  return {denormalize_coordinate(*this, 0, p[0]), denormalize_coordinate(*this, 1, p[1]), denormalize_coordinate(*this, 2, p[2])};
}

void Normalization::denormalize_action(double* a) const {
  for (int i = 0; i < 3; ++i) a[i] = denormalize_coordinate(*this, i, a[i]);
  a[9] = (a[9] + 1) / 2 * max_gripper_width_m;
}

double Normalization::position_distance_m(const double* a, const double* b) const {
  // Denormalised exactly as denormalize_action does, so the distance equals the one between two
  // denormalised actions to the last bit.
  double d[3];
  for (int i = 0; i < 3; ++i) d[i] = denormalize_coordinate(*this, i, a[i]) - denormalize_coordinate(*this, i, b[i]);
  return std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
}

Eigen::Vector3d Normalization::normalize_relative_track(const Eigen::Vector3d& d) const {
  return (d.array() / rel_track_range.array()).cwiseMax(-1.0).cwiseMin(1.0);
}

bool Normalization::in_crop_box(const Eigen::Vector3d& p) const {
  return (p.array() >= crop_min.array()).all() && (p.array() <= crop_max.array()).all();
}

nlohmann::json Normalization::to_json() const {
  auto v = [](const Eigen::Vector3d& x) { return std::vector<double>{x[0], x[1], x[2]}; };
  return {{"trans_min", v(trans_min)}, {"trans_max", v(trans_max)}, {"crop_min", v(crop_min)}, {"crop_max", v(crop_max)}, {"max_gripper_width_m", max_gripper_width_m},
          {"rel_track_range", v(rel_track_range)}, {"rotation", "6d, unnormalised"}};
}

Normalization Normalization::from_json(const nlohmann::json& j) {
  auto v = [](const nlohmann::json& x) { return Eigen::Vector3d(x[0].get<double>(), x[1].get<double>(), x[2].get<double>()); };
  Normalization n;
  n.trans_min = v(j.at("trans_min"));
  n.trans_max = v(j.at("trans_max"));
  n.crop_min = j.contains("crop_min") ? v(j.at("crop_min")) : n.trans_min;
  n.crop_max = j.contains("crop_max") ? v(j.at("crop_max")) : n.trans_max;
  n.max_gripper_width_m = j.at("max_gripper_width_m");
  n.rel_track_range = v(j.at("rel_track_range"));
  return n;
}

}  // namespace histpol::dataset
