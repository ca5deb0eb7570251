// Colour re-detection of a lost object: a hue-saturation histogram of the object (first-frame
// mask) against one of the rest of the scene, kept up to date while the object is tracked, so
// colours that enter the scene later (the human hand) are not taken for it. Only objects whose
// colour sets them apart get a model; for those, the blob of object-coloured pixels is where to
// look for the object when Lucas-Kanade and ORB cannot find it (a small uniformly coloured toy
// in the hand that carried it, or dropped into a box).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace histpol::perception {

struct ColorModelOptions {
  int hue_bins = 30;
  int saturation_bins = 16;
  int min_saturation = 60;             // greyer pixels carry no usable hue (neither model counts them)
  int min_value = 40;                  // nor do dark ones
  int step_px = 2;                     // colours are read on a grid with this spacing (both axes)
  double object_ratio = 0.7;           // P(c|object) / (P(c|object) + P(c|scene)) of an object pixel
  double distinct_min_object = 0.5;    // distinctive: at least this share of the object's pixels ...
  double distinct_max_scene = 0.002;   // ... and at most this share of the scene's are object pixels
  double scene_update_rate = 0.2;      // weight of a new frame in the running scene histogram
  int min_blob_px = 8;                 // grid pixels a found blob needs
};

// The frame as the colour model reads it: HSV on the `step_px` grid.
cv::Mat color_grid(const cv::Mat& bgr, const ColorModelOptions& options);

class ColorModel {
 public:
  ColorModel() = default;
  // Learns the object's colours under `mask` (CV_8U, full resolution) and the scene's elsewhere.
  ColorModel(const cv::Mat& grid_hsv, const cv::Mat& mask, const ColorModelOptions& options);

  bool distinctive() const { return distinctive_; }
  // Blends the frame's colours outside `exclude` (CV_8U at full resolution, non-zero: where the
  // tracked objects are) into the scene histogram.
  void update_scene(const cv::Mat& grid_hsv, const cv::Mat& exclude);
  // Full-resolution pixels of the largest blob of object colour outside `exclude`; empty when no
  // blob has `min_blob_px` grid pixels.
  std::vector<cv::Point2f> find(const cv::Mat& grid_hsv, const cv::Mat& exclude) const;
  // Whether full-resolution pixel (u, v) has the object's colour.
  bool matches(const cv::Mat& grid_hsv, double u, double v) const;

 private:
  void update_ratio();
  int bin(const cv::Vec3b& hsv) const;  // histogram bin (hue * saturation_bins + saturation), -1: no usable colour
  cv::Mat histogram(const cv::Mat& grid_hsv, const cv::Mat& grid_mask) const;  // normalised, CV_32F
  cv::Mat object_pixels(const cv::Mat& grid_hsv) const;                         // CV_8U on the grid

  ColorModelOptions opt_;
  cv::Mat object_hist_, scene_hist_, ratio_;  // hue_bins x saturation_bins, CV_32F
  bool distinctive_ = false;
};

}  // namespace histpol::perception
