// A stream of realistic 640x480 RGB-D frames for benchmarks: the real TUM Kinect frame (with its
// real sensor noise) under a simulated camera pan of one pixel per frame, so consecutive frames
// differ the way a recording's do. Falls back to a procedural scene when ../shared is absent.
#pragma once

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

namespace histpol::bench {

class RealFrames {
 public:
  explicit RealFrames(const std::filesystem::path& shared_data) {
    color_ = cv::imread((shared_data / "TUM_color.png").string(), cv::IMREAD_COLOR);
    cv::Mat d = cv::imread((shared_data / "TUM_depth.png").string(), cv::IMREAD_UNCHANGED);
    if (color_.empty() || d.empty()) {
      color_.create(480, 640, CV_8UC3);
      cv::randu(color_, 0, 255);
      cv::GaussianBlur(color_, color_, {0, 0}, 3);
      d = cv::Mat(480, 640, CV_16UC1, cv::Scalar(5000));
    }
    d.convertTo(depth_mm_, CV_16U, 1.0 / 5.0);  // TUM's 1/5000 m to millimetres
  }
  void frame(int i, cv::Mat& color, cv::Mat& depth_mm) const {
    // Integer shifts keep the sensor noise intact (interpolation would smooth it away).
    const double dx = i % 60, dy = (i / 2) % 30;
    const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, -dx, 0, 1, -dy);
    cv::warpAffine(color_, color, shift, color_.size(), cv::INTER_NEAREST, cv::BORDER_REFLECT);
    cv::warpAffine(depth_mm_, depth_mm, shift, depth_mm_.size(), cv::INTER_NEAREST, cv::BORDER_REFLECT);
  }

 private:
  cv::Mat color_;
  cv::Mat depth_mm_;
};

}  // namespace histpol::bench
