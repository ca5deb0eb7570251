// The motion of whatever covers an object (the human hand, another object), estimated from the
// pixels where the depth is nearer than the object's surface. An object the hand covers and then
// carries away moves with its occluder; the tracker uses this as one motion prediction.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "libcore/perception/depth_fit.hpp"

namespace histpol::perception {

struct OccluderOptions {
  double nearer_m = 0.02;       // depth this much nearer than the surface is an occluder
  int max_points = 16;          // occluder pixels kept per object (spread over its surface)
  int min_points = 4;           // fewer tracked occluder pixels give no estimate
  double consensus_m = 0.012;   // displacements within this of the median agree
  double min_agreeing = 0.6;    // share of the displacements that must agree
};

// Where an object is covered in one frame: pixels and the occluder's 3D points (base frame).
struct OccluderSample {
  std::vector<cv::Point2f> px;
  std::vector<Eigen::Vector3d> X_base;
};

// At most `max_points` pixels, spread over the surface, where the object at pose T is covered.
OccluderSample occluder_pixels(const SurfaceModel& surface, const Eigen::Matrix4d& T, const DepthView& view,
                               const OccluderOptions& options = {});

// The occluder's translation (base frame) from `before` to where Lucas-Kanade found its pixels
// in the current frame (`to`, `ok`, depth `after`): the median 3D displacement, when enough of
// them agree with it. Rotation is not estimated: over a frame the hand mostly translates what it
// carries.
std::optional<Eigen::Vector3d> occluder_translation(const OccluderSample& before, const std::vector<cv::Point2f>& to,
                                                    const std::vector<uint8_t>& ok, const DepthView& after,
                                                    const OccluderOptions& options = {});

}  // namespace histpol::perception
