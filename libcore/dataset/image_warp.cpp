// The plane-induced homography of a rigid scene shift, and the image warp that applies it.
#include "libcore/dataset/image_warp.hpp"

#include <Eigen/LU>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include "libcore/base/error.hpp"

namespace histpol::dataset {

Eigen::Matrix3d intrinsics_for_resized_image(const Eigen::Matrix3d& K, int width0, int height0, int width, int height) {
  if (width0 <= 0 || height0 <= 0 || width <= 0 || height <= 0) throw Error("image sizes must be positive");
  const double sx = static_cast<double>(width) / width0, sy = static_cast<double>(height) / height0;
  Eigen::Matrix3d S;
  S << sx, 0, 0.5 * sx - 0.5, 0, sy, 0.5 * sy - 0.5, 0, 0, 1;
  return S * K;
}

Eigen::Matrix3d scene_shift_homography(const ImageCamera& camera, const Eigen::Matrix4d& T_aug, double plane_z) {
  // A plane point (x, y, plane_z) is P q with q = (x, y, 1); it projects to K [I 0] T_cam_base P q.
  Eigen::Matrix<double, 4, 3> P = Eigen::Matrix<double, 4, 3>::Zero();
  P(0, 0) = 1, P(1, 1) = 1, P(2, 2) = plane_z, P(3, 2) = 1;
  const Eigen::Matrix<double, 3, 4> project = camera.K * camera.T_base_cam.inverse().topRows<3>();
  const Eigen::Matrix3d from_plane = project * P, shifted = project * T_aug * P;
  return shifted * from_plane.inverse();
}

cv::Mat warp_image_with_scene_shift(const cv::Mat& image, const ImageCamera& camera, const Eigen::Matrix4d& T_aug,
                                    double plane_z) {
  cv::Mat H, out;
  cv::eigen2cv(scene_shift_homography(camera, T_aug, plane_z), H);
  cv::warpPerspective(image, out, H, image.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return out;
}

}  // namespace histpol::dataset
