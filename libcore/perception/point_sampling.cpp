// Seeded random and farthest-point sampling inside object masks.
#include "libcore/perception/point_sampling.hpp"

#include <opencv2/imgproc.hpp>
#include <random>

#include "libcore/base/error.hpp"

namespace histpol::perception {

std::vector<cv::Point> sample_points(const cv::Mat& mask, const cv::Mat& depth, const SamplingOptions& opt,
                                     const std::string& object) {
  cv::Mat eroded = mask > 0;
  if (opt.erode_px > 0) {
    const int k = 2 * opt.erode_px + 1;
    cv::Mat shrunk;
    cv::erode(eroded, shrunk, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
    if (cv::countNonZero(shrunk & (depth > 0)) > 0) eroded = shrunk;  // tiny objects keep their mask
  }
  std::vector<cv::Point> candidates;
  for (int y = 0; y < eroded.rows; ++y)
    for (int x = 0; x < eroded.cols; ++x)
      if (eroded.at<uint8_t>(y, x) && depth.at<uint16_t>(y, x) > 0) candidates.emplace_back(x, y);
  if (candidates.empty())
    throw Error("object '" + object + "' has no mask pixel with valid depth", ErrorContext{"", {}, object,
                                                                                          "enlarge the prompt box or pick another frame"});
  const int k = std::min<int>(opt.points_per_object, static_cast<int>(candidates.size()));
  std::mt19937_64 rng(opt.seed ^ std::hash<std::string>{}(object));
  std::vector<cv::Point> out;
  if (opt.method == SamplingOptions::Method::kRandom) {
    std::vector<size_t> idx(candidates.size());
    for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
    for (int i = 0; i < k; ++i) {
      std::uniform_int_distribution<size_t> pick(static_cast<size_t>(i), idx.size() - 1);
      std::swap(idx[static_cast<size_t>(i)], idx[pick(rng)]);
      out.push_back(candidates[idx[static_cast<size_t>(i)]]);
    }
    return out;
  }
  // Farthest-point sampling from a random start, in pixel space.
  std::vector<double> dist(candidates.size(), 1e18);
  size_t current = std::uniform_int_distribution<size_t>(0, candidates.size() - 1)(rng);
  for (int i = 0; i < k; ++i) {
    out.push_back(candidates[current]);
    size_t best = 0;
    for (size_t j = 0; j < candidates.size(); ++j) {
      const cv::Point d = candidates[j] - candidates[current];
      dist[j] = std::min(dist[j], static_cast<double>(d.dot(d)));
      if (dist[j] > dist[best]) best = j;
    }
    current = best;
  }
  return out;
}

}  // namespace histpol::perception
