// Choosing the K tracked points of an object on the first frame: inside the eroded mask, on
// valid depth, either uniformly at random (seeded, as the paper) or by farthest-point sampling.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace histpol::perception {

struct SamplingOptions {
  int points_per_object = 5;    // K; the paper uses 5
  enum class Method { kRandom, kFarthest } method = Method::kRandom;
  int erode_px = 3;             // keep clear of mask borders, where depth mixes surfaces
  uint64_t seed = 0;
};

// Returns pixel positions (x, y). Throws histpol::Error (naming `object`) when the mask has no
// pixel with valid depth after erosion.
std::vector<cv::Point> sample_points(const cv::Mat& mask_u8, const cv::Mat& depth_u16, const SamplingOptions& options,
                                     const std::string& object);

}  // namespace histpol::perception
