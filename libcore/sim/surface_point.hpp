// The object surface point under a tracker's query pixel, for oracle tracks. Masks come from a
// noisy first frame, so a query pixel can fall just off its object; it then moves to the
// nearest candidate pixel that shows the object. Offline oracle tracks (trackeval) and live ones
// (runtime) share this rule, so both follow the same points.
#pragma once

#include <cmath>
#include <limits>
#include <optional>
#include <opencv2/core.hpp>
#include <utility>
#include <vector>

#include "libcore/sim/types.hpp"

namespace histpol::sim {

// `locate(x, y)` gives the (object index, object-frame point) seen at pixel (x, y), if any.
// Returns nothing when neither the query pixel nor any candidate shows `object`; `relocated`
// says whether a candidate was used.
template <class Locate>
std::optional<std::pair<int, Vec3>> surface_point_near(Locate&& locate, int object, double u, double v,
                                                       const std::vector<cv::Point>& candidates, bool& relocated) {
  relocated = false;
  if (auto hit = locate(static_cast<int>(std::lround(u)), static_cast<int>(std::lround(v))); hit && hit->first == object) return hit;
  std::optional<std::pair<int, Vec3>> nearest;
  double best = std::numeric_limits<double>::max();
  for (const cv::Point& p : candidates) {
    const double d = std::hypot(p.x - u, p.y - v);
    if (d >= best) continue;
    if (auto hit = locate(p.x, p.y); hit && hit->first == object) best = d, nearest = hit;
  }
  relocated = nearest.has_value();
  return nearest;
}

}  // namespace histpol::sim
