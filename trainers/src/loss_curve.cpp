// Drawing the loss curve with OpenCV.
#include "trainers/src/loss_curve.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "libcore/base/atomic_file.hpp"

namespace histpol::trainers {

void write_loss_curve(const std::filesystem::path& png, const LossLog& log, const std::string& title) {
  const int W = 800, H = 480, left = 70, right = 20, top = 40, bottom = 50;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(img, title, {left, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {0, 0, 0}, 1, cv::LINE_AA);
  const size_t n = log.train.size();
  float lo = 1e30f, hi = -1e30f;
  for (float v : log.train)
    if (std::isfinite(v) && v > 0) lo = std::min(lo, v), hi = std::max(hi, v);
  for (const auto& [s, v] : log.val)
    if (std::isfinite(v) && v > 0) lo = std::min(lo, v), hi = std::max(hi, v);
  if (n >= 2 && lo < hi) {
    const double l0 = std::log10(lo), l1 = std::log10(hi) + 1e-9;
    auto X = [&](double step) { return left + static_cast<int>(step / static_cast<double>(n - 1) * (W - left - right)); };
    auto Y = [&](double v) { return top + static_cast<int>((l1 - std::log10(std::max<double>(v, lo))) / (l1 - l0) * (H - top - bottom)); };
    cv::rectangle(img, {left, top}, {W - right, H - bottom}, {160, 160, 160});
    for (int d = static_cast<int>(std::floor(l0)); d <= static_cast<int>(std::ceil(l1)); ++d)
      for (int m : {1, 2, 5}) {
        const double v = m * std::pow(10.0, d);
        if (v < lo || v > hi) continue;
        const int y = Y(v);
        cv::line(img, {left, y}, {W - right, y}, {230, 230, 230});
        char label[32];
        std::snprintf(label, sizeof label, "%g", v);
        cv::putText(img, label, {5, y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {90, 90, 90}, 1, cv::LINE_AA);
      }
    for (size_t i = 1; i < n; ++i)
      cv::line(img, {X(i - 1.0), Y(log.train[i - 1])}, {X(static_cast<double>(i)), Y(log.train[i])}, {235, 200, 170}, 1, cv::LINE_AA);
    // An exponential moving average shows the trend through the per-batch noise.
    double ema = log.train[0];
    cv::Point prev(X(0), Y(ema));
    for (size_t i = 1; i < n; ++i) {
      ema = 0.95 * ema + 0.05 * log.train[i];
      const cv::Point p(X(static_cast<double>(i)), Y(ema));
      cv::line(img, prev, p, {180, 90, 20}, 2, cv::LINE_AA);
      prev = p;
    }
    for (size_t i = 0; i < log.val.size(); ++i) {
      const cv::Point p(X(static_cast<double>(log.val[i].first - 1)), Y(log.val[i].second));
      if (i > 0) cv::line(img, {X(static_cast<double>(log.val[i - 1].first - 1)), Y(log.val[i - 1].second)}, p, {40, 40, 220}, 2, cv::LINE_AA);
      cv::circle(img, p, 4, {40, 40, 220}, cv::FILLED, cv::LINE_AA);
    }
    char steps[64];
    std::snprintf(steps, sizeof steps, "step %zu", n);
    cv::putText(img, "0", {left, H - bottom + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {90, 90, 90}, 1, cv::LINE_AA);
    cv::putText(img, steps, {W - right - 80, H - bottom + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {90, 90, 90}, 1, cv::LINE_AA);
  }
  cv::putText(img, "train (EMA 0.95)", {left + 10, H - 15}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {180, 90, 20}, 1, cv::LINE_AA);
  cv::putText(img, "validation", {left + 200, H - 15}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {40, 40, 220}, 1, cv::LINE_AA);
  std::vector<uint8_t> bytes;
  cv::imencode(".png", img, bytes);
  write_file_atomic(png, std::span<const uint8_t>(bytes));
}

}  // namespace histpol::trainers
