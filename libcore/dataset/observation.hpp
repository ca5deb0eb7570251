// The policy inputs made from one camera frame and a track history. The dataset builder (for
// training) and the deploy runtime (live) both call these, so a policy sees the same inputs in
// training and on the robot.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "libcore/dataset/normalization.hpp"
#include "libcore/geometry/camera.hpp"

namespace histpol::dataset {

// The image observation: colour (BGR) resized to width x height with area interpolation.
cv::Mat image_observation(const cv::Mat& color_bgr, int width, int height);

// The cloud observation: depth back-projected every `stride_px` pixels, moved to the base frame,
// cropped to the normalisation's workspace box and voxel-downsampled (PCL VoxelGrid).
// Rows are [x, y, z (base, metres), r, g, b (in [0, 1])].
std::vector<float> cloud_observation(const cv::Mat& color_bgr, const cv::Mat& depth_u16,
                                     const geometry::PinholeCamera& camera, double depth_scale,
                                     const Eigen::Matrix4d& T_base_cam, const Normalization& norm,
                                     double voxel_m, int stride_px);

// Absolute point tracks, row-major [N, K, T, 3] (base frame, metres), with visibility [N, K, T].
struct TrackHistoryView {
  const float* points = nullptr;
  const uint8_t* visible = nullptr;
  int num_objects = 0, points_per_object = 0;
  int64_t frames = 0;  // T, the row stride of each track
};

// The encoder inputs for the first `history` frames of every track (paper Sec. III-C, step 1):
// each point's displacement from its first position, rotated by R_aug (SE(3) augmentation moves
// displacements by its rotation only) and normalised; the visibility flags; and each point's
// absolute position at the last history frame (T_aug applied), normalised to the workspace box.
struct TrackFeatures {
  std::vector<float> displacement;   // N x K x history x 3
  std::vector<uint8_t> visible;      // N x K x history
  std::vector<float> last_position;  // N x K x 3, in [-1, 1]
};
TrackFeatures track_features(const TrackHistoryView& tracks, int64_t history, const Normalization& norm,
                             const Eigen::Matrix4d& T_aug = Eigen::Matrix4d::Identity());

}  // namespace histpol::dataset
