// RISE-style normalisation (reference-implementation.md Sec. 1.3, 2.3), stored with each dataset:
//   xyz   -> (x - min) / (max - min) * 2 - 1 over a workspace box (RISE's TRANS_MIN / TRANS_MAX),
//   width -> w / max_width * 2 - 1 (MAX_GRIPPER_WIDTH 0.11 m),
//   rot6d -> unchanged,
//   clouds: cropped to a workspace box (crop_min / crop_max), which is the action box unless the
//   action box was fitted to the demonstrations (histpol dataset --fit-workspace): a fitted box
//   is the TCP's range, and the objects the policy must see lie partly outside it.
//   tracks: relative to each point's first position, divided by a per-axis range (RISE's
//   REL_TRACK range), clipped to [-1, 1].
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace histpol::dataset {

struct Normalization {
  Eigen::Vector3d trans_min{0.1, -0.6, -0.1};   // base frame, metres (workspace widened for augmentation)
  Eigen::Vector3d trans_max{1.0, 0.6, 0.6};
  Eigen::Vector3d crop_min{0.1, -0.6, -0.1};    // the cloud's crop box (base frame, metres)
  Eigen::Vector3d crop_max{1.0, 0.6, 0.6};
  double max_gripper_width_m = 0.11;
  Eigen::Vector3d rel_track_range{0.5, 0.5, 0.5};  // metres of displacement mapped to +-1

  void normalize_action(double* a10) const;     // in place, 10-D
  void denormalize_action(double* a10) const;
  // The distance in metres between the positions of two normalised actions (10-D each): how far
  // apart the two TCP targets are in the base frame.
  double position_distance_m(const double* a10, const double* b10) const;
  // A base-frame position to the workspace's [-1, 1] (unclipped), as the action's xyz.
  Eigen::Vector3d normalize_position(const Eigen::Vector3d& p_base) const;
  // Its inverse: a normalised position (an action's xyz, an object's position) in base metres.
  Eigen::Vector3d denormalize_position(const Eigen::Vector3d& p_normalised) const;
  Eigen::Vector3d normalize_relative_track(const Eigen::Vector3d& displacement_m) const;
  bool in_crop_box(const Eigen::Vector3d& p_base) const;

  nlohmann::json to_json() const;
  // Without crop_min / crop_max (datasets and bundles written before they existed) the crop box
  // is the action box, as it then was.
  static Normalization from_json(const nlohmann::json& j);
};

}  // namespace histpol::dataset
