// ORB appearance matching and RANSAC/Kabsch placement of lost objects.
#include "libcore/perception/redetection.hpp"

#include <random>

#include "libcore/perception/rigid_fit.hpp"

namespace histpol::perception {

bool look_alike(const ObjectAppearance& a, const ObjectAppearance& b) {
  if (a.descriptors.rows < 8 || b.descriptors.rows < 8) return false;
  cv::BFMatcher matcher(cv::NORM_HAMMING);
  std::vector<cv::DMatch> matches;
  matcher.match(a.descriptors, b.descriptors, matches);
  int close = 0;
  for (const cv::DMatch& m : matches) close += m.distance < 40;
  return 3 * close >= a.descriptors.rows;
}

Redetector::Redetector(const RedetectOptions& options) : opt_(options), orb_(cv::ORB::create(500)) {}

ObjectAppearance Redetector::describe(const cv::Mat& gray, const cv::Mat& mask, const DepthView& view) {
  ObjectAppearance a;
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  orb_->detectAndCompute(gray, mask > 0, keypoints, descriptors);
  for (size_t j = 0; j < keypoints.size(); ++j) {
    const double z = median_depth_m(view, keypoints[j].pt.x, keypoints[j].pt.y);
    if (z <= 0) continue;
    a.descriptors.push_back(descriptors.row(static_cast<int>(j)));
    a.model.push_back(geometry::transform_point(view.T_base_cam, view.cam.backproject(keypoints[j].pt.x, keypoints[j].pt.y, z)));
  }
  return a;
}

std::optional<Eigen::Matrix4d> Redetector::find(const ObjectAppearance& object, const cv::Mat& gray, int frame,
                                                const cv::Mat& excluded, const DepthView& view, uint64_t seed) {
  if (object.descriptors.rows < opt_.min_inliers) return std::nullopt;
  if (detected_frame_ != frame) {
    keypoints_.clear();
    orb_->detectAndCompute(gray, cv::noArray(), keypoints_, descriptors_);
    detected_frame_ = frame;
  }
  if (descriptors_.empty()) return std::nullopt;
  cv::Mat candidates(descriptors_.rows, 1, CV_8U);
  for (int i = 0; i < descriptors_.rows; ++i) {
    const cv::Point2f p = keypoints_[static_cast<size_t>(i)].pt;
    candidates.at<uint8_t>(i) =
        !excluded.empty() && excluded.at<uint8_t>(static_cast<int>(p.y), static_cast<int>(p.x)) ? 0 : 1;
  }
  cv::BFMatcher matcher(cv::NORM_HAMMING);
  std::vector<std::vector<cv::DMatch>> knn;
  matcher.knnMatch(object.descriptors, descriptors_, knn, 2, cv::repeat(candidates.t(), object.descriptors.rows, 1));
  std::vector<Eigen::Vector3d> model, observed;
  for (const auto& m : knn) {
    if (m.size() < 2 || m[0].distance > opt_.ratio * m[1].distance) continue;
    const cv::Point2f p = keypoints_[static_cast<size_t>(m[0].trainIdx)].pt;
    const double z = median_depth_m(view, p.x, p.y);
    if (z <= 0) continue;
    model.push_back(object.model[static_cast<size_t>(m[0].queryIdx)]);
    observed.push_back(geometry::transform_point(view.T_base_cam, view.cam.backproject(p.x, p.y, z)));
  }
  const int n = static_cast<int>(model.size());
  if (n < opt_.min_inliers) return std::nullopt;
  auto inliers = [&](const Eigen::Matrix4d& T, std::vector<Eigen::Vector3d>* m2, std::vector<Eigen::Vector3d>* o2) {
    int count = 0;
    for (size_t j = 0; j < model.size(); ++j) {
      if ((geometry::transform_point(T, model[j]) - observed[j]).norm() >= opt_.inlier_m) continue;
      ++count;
      if (m2) m2->push_back(model[j]), o2->push_back(observed[j]);
    }
    return count;
  };
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, model.size() - 1);
  Eigen::Matrix4d best = Eigen::Matrix4d::Identity();
  int best_count = 0;
  for (int it = 0; it < opt_.ransac_iterations; ++it) {
    const size_t a = pick(rng), b = pick(rng), c = pick(rng);
    if (a == b || b == c || a == c) continue;
    if ((model[a] - model[b]).norm() < 0.01 || (model[a] - model[c]).norm() < 0.01) continue;
    const Eigen::Matrix4d T = kabsch({model[a], model[b], model[c]}, {observed[a], observed[b], observed[c]});
    if (const int count = inliers(T, nullptr, nullptr); count > best_count) best = T, best_count = count;
  }
  // A quarter of the ratio-test survivors must agree: repeated texture yields many wrong matches.
  if (best_count < opt_.min_inliers || 4 * best_count < n) return std::nullopt;
  std::vector<Eigen::Vector3d> m2, o2;
  inliers(best, &m2, &o2);
  return fit_rigid(m2, o2, best, opt_.fit).T;
}

}  // namespace histpol::perception
