// Hue-saturation histograms of an object and of the scene, and the object-coloured blob search.
#include "libcore/perception/color_model.hpp"

#include <algorithm>

#include <opencv2/imgproc.hpp>

namespace histpol::perception {

cv::Mat color_grid(const cv::Mat& bgr, const ColorModelOptions& o) {
  cv::Mat small, hsv;
  cv::resize(bgr, small, cv::Size(bgr.cols / o.step_px, bgr.rows / o.step_px), 0, 0, cv::INTER_NEAREST);
  cv::cvtColor(small, hsv, cv::COLOR_BGR2HSV);
  return hsv;
}

namespace {
cv::Mat to_grid(const cv::Mat& full, const cv::Size& grid) {
  cv::Mat out;
  cv::resize(full, out, grid, 0, 0, cv::INTER_NEAREST);
  return out;
}
}  // namespace

ColorModel::ColorModel(const cv::Mat& grid_hsv, const cv::Mat& mask, const ColorModelOptions& options) : opt_(options) {
  cv::Mat object = to_grid(mask, grid_hsv.size()) > 0, near, scene;
  // Pixels next to the object mix its colour with the background's: neither model gets them.
  cv::dilate(object, near, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  cv::bitwise_not(near, scene);
  object_hist_ = histogram(grid_hsv, object);
  scene_hist_ = histogram(grid_hsv, scene);
  update_ratio();
  const cv::Mat hits = object_pixels(grid_hsv);
  const int n_object = cv::countNonZero(object), n_scene = cv::countNonZero(scene);
  const int object_hits = cv::countNonZero(hits & object), scene_hits = cv::countNonZero(hits & scene);
  distinctive_ = n_object > 0 && object_hits >= opt_.distinct_min_object * n_object &&
                 scene_hits <= opt_.distinct_max_scene * n_scene;
}

int ColorModel::bin(const cv::Vec3b& hsv) const {
  if (hsv[1] < opt_.min_saturation || hsv[2] < opt_.min_value) return -1;
  const int h = std::min(opt_.hue_bins - 1, hsv[0] * opt_.hue_bins / 180);  // OpenCV hue: 0-179
  const int s = std::min(opt_.saturation_bins - 1, (hsv[1] - opt_.min_saturation) * opt_.saturation_bins / (256 - opt_.min_saturation));
  return h * opt_.saturation_bins + s;
}

cv::Mat ColorModel::histogram(const cv::Mat& hsv, const cv::Mat& grid_mask) const {
  cv::Mat h = cv::Mat::zeros(opt_.hue_bins, opt_.saturation_bins, CV_32F);
  double total = 0;
  for (int y = 0; y < hsv.rows; ++y) {
    const cv::Vec3b* row = hsv.ptr<cv::Vec3b>(y);
    const uint8_t* m = grid_mask.ptr<uint8_t>(y);
    for (int x = 0; x < hsv.cols; ++x) {
      const int b = m[x] ? bin(row[x]) : -1;
      if (b < 0) continue;
      h.at<float>(b / opt_.saturation_bins, b % opt_.saturation_bins) += 1;
      ++total;
    }
  }
  if (total > 0) h /= total;
  return h;
}

void ColorModel::update_ratio() {
  ratio_ = object_hist_ / (object_hist_ + scene_hist_ + 1e-4);
}

bool ColorModel::matches(const cv::Mat& hsv, double u, double v) const {
  const int x = std::clamp(static_cast<int>(u) / opt_.step_px, 0, hsv.cols - 1), y = std::clamp(static_cast<int>(v) / opt_.step_px, 0, hsv.rows - 1);
  const int b = bin(hsv.at<cv::Vec3b>(y, x));
  return b >= 0 && ratio_.at<float>(b / opt_.saturation_bins, b % opt_.saturation_bins) >= opt_.object_ratio;
}

cv::Mat ColorModel::object_pixels(const cv::Mat& hsv) const {
  cv::Mat out = cv::Mat::zeros(hsv.size(), CV_8U);
  for (int y = 0; y < hsv.rows; ++y) {
    const cv::Vec3b* row = hsv.ptr<cv::Vec3b>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < hsv.cols; ++x) {
      const int b = bin(row[x]);
      o[x] = b >= 0 && ratio_.at<float>(b / opt_.saturation_bins, b % opt_.saturation_bins) >= opt_.object_ratio ? 255 : 0;
    }
  }
  return out;
}

void ColorModel::update_scene(const cv::Mat& hsv, const cv::Mat& exclude) {
  if (!distinctive_) return;
  const cv::Mat scene = to_grid(exclude, hsv.size()) == 0;
  scene_hist_ = (1 - opt_.scene_update_rate) * scene_hist_ + opt_.scene_update_rate * histogram(hsv, scene);
  update_ratio();
}

std::vector<cv::Point2f> ColorModel::find(const cv::Mat& hsv, const cv::Mat& exclude) const {
  std::vector<cv::Point2f> out;
  if (!distinctive_) return out;
  cv::Mat hits = object_pixels(hsv);
  if (!exclude.empty()) hits.setTo(0, to_grid(exclude, hsv.size()));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(hits, labels, stats, centroids, 8, CV_32S);
  int best = 0;
  for (int i = 1; i < n; ++i)
    if (stats.at<int>(i, cv::CC_STAT_AREA) >= opt_.min_blob_px &&
        (best == 0 || stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA)))
      best = i;
  if (best == 0) return out;
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x)
      if (labels.at<int>(y, x) == best)
        out.emplace_back(static_cast<float>(x * opt_.step_px), static_cast<float>(y * opt_.step_px));
  return out;
}

}  // namespace histpol::perception
