// Depth-image lifting.
#include "libcore/geometry/camera.hpp"

#include "libcore/base/error.hpp"

namespace histpol::geometry {

PinholeCamera PinholeCamera::from_K(const Eigen::Matrix3d& K, int width, int height) {
  if (!(K(0, 0) > 0 && K(1, 1) > 0)) throw Error("camera intrinsics need positive focal lengths");
  return {K(0, 0), K(1, 1), K(0, 2), K(1, 2), width, height};
}

std::vector<LiftedPoint> depth_to_points(const cv::Mat& depth, const PinholeCamera& cam, double depth_scale, int stride) {
  if (depth.type() != CV_16UC1) throw Error("depth_to_points needs a 16-bit single-channel depth image");
  std::vector<LiftedPoint> out;
  for (int v = 0; v < depth.rows; v += stride) {
    const auto* row = depth.ptr<uint16_t>(v);
    for (int u = 0; u < depth.cols; u += stride)
      if (row[u] != 0) out.push_back({cam.backproject(u, v, row[u] / depth_scale), u, v});
  }
  return out;
}

Eigen::Vector3d transform_point(const Eigen::Matrix4d& T, const Eigen::Vector3d& X) {
  return T.topLeftCorner<3, 3>() * X + T.topRightCorner<3, 1>();
}

}  // namespace histpol::geometry
