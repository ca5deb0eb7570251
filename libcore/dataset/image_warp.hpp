// The image half of the SE(3) augmentation: where a rigid shift of the scene moves its pixels.
//
// SE(3) augmentation moves tracks, proprioception and actions by one transform T_aug (a rotation
// about z and an xy shift, base frame). Left alone, the image then disagrees with them by up to
// the shift, and a toy 4 cm across can sit a toy's width from where its track says. Warping the
// image by the homography the shift induces on a horizontal plane moves everything at that
// plane's height exactly where T_aug moves it; points above or below it move with a parallax
// error proportional to their height difference over their depth.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace histpol::dataset {

// The fixed camera of an image dataset at the cached image size.
struct ImageCamera {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();         // pixels of the cached image
  Eigen::Matrix4d T_base_cam = Eigen::Matrix4d::Identity();
};

// K of a `width` x `height` image scaled from one of `width0` x `height0` (pixel centres kept:
// u' = (u + 0.5) s - 0.5, as cv::resize maps them).
Eigen::Matrix3d intrinsics_for_resized_image(const Eigen::Matrix3d& K, int width0, int height0, int width, int height);

// The 3x3 homography taking a pixel of a point on the plane z = plane_z (base frame) to the pixel
// of that point moved by T_aug. T_aug must keep the plane (rotation about z, any translation in
// xy), which the SE(3) augmentation's transforms do.
Eigen::Matrix3d scene_shift_homography(const ImageCamera& camera, const Eigen::Matrix4d& T_aug, double plane_z);

// `image` warped by scene_shift_homography (bilinear, edges replicated).
cv::Mat warp_image_with_scene_shift(const cv::Mat& image, const ImageCamera& camera, const Eigen::Matrix4d& T_aug,
                                    double plane_z);

}  // namespace histpol::dataset
