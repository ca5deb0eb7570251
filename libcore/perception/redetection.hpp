// Re-detection of a lost object anywhere in the frame from its first-frame appearance (ORB
// descriptors lifted to 3D), by descriptor matching and a RANSAC/Kabsch rigid motion. The 3D
// tracker calls it for objects it has lost; everything about where to look lives here.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "libcore/perception/depth_fit.hpp"
#include "libcore/perception/rigid_fit.hpp"

namespace histpol::perception {

struct RedetectOptions {
  int min_inliers = 8;          // matches that must agree on the motion
  float ratio = 0.8f;           // Lowe's ratio test on Hamming distances
  double inlier_m = 0.015;      // a lifted match farther than this from the motion is an outlier
  int ransac_iterations = 200;
  RigidFitOptions fit;          // the final refinement on the inliers
};

// An object's first-frame appearance: ORB descriptors and their frame-0 base-frame positions.
struct ObjectAppearance {
  cv::Mat descriptors;
  std::vector<Eigen::Vector3d> model;
};

// Whether two objects look the same: most of a's descriptors have a near-identical one in b
// (identical textures give Hamming distances far below those of different surfaces).
bool look_alike(const ObjectAppearance& a, const ObjectAppearance& b);

class Redetector {
 public:
  explicit Redetector(const RedetectOptions& options = {});

  // Describes the object under `mask` (CV_8U) in the first frame; keypoints without depth are skipped.
  ObjectAppearance describe(const cv::Mat& gray, const cv::Mat& mask, const DepthView& view);

  // The object's pose (frame-0 base -> current base) if its appearance is found in `gray`.
  // Keypoints on `excluded` pixels (CV_8U, non-zero; e.g. what other tracked objects explain) are
  // not candidates. Keypoints are detected once per `frame` and shared by all lost objects.
  std::optional<Eigen::Matrix4d> find(const ObjectAppearance& object, const cv::Mat& gray, int frame,
                                      const cv::Mat& excluded, const DepthView& view, uint64_t seed);

 private:
  RedetectOptions opt_;
  cv::Ptr<cv::ORB> orb_;
  int detected_frame_ = -1;  // the frame `keypoints_` belong to
  std::vector<cv::KeyPoint> keypoints_;
  cv::Mat descriptors_;
};

}  // namespace histpol::perception
