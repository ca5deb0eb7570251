// Ground-truth point tracks from the live simulator.
#include "libcore/runtime/oracle_tracks.hpp"

#include <chrono>

#include "libcore/base/error.hpp"
#include "libcore/sim/surface_point.hpp"

namespace histpol::runtime {

void OracleTracks::start(sim::SimEnv& env, const std::vector<perception::TrackQuery>& queries) {
  points_.clear();
  frames_xyz_.clear();
  frames_visible_.clear();
  stats_ = {};
  num_objects_ = static_cast<int>(queries.size());
  points_per_object_ = queries.empty() ? 0 : static_cast<int>(queries[0].query_px.size());
  for (const perception::TrackQuery& q : queries) {
    const int object = env.world().find(q.name);
    if (object < 0) throw Error("no object '" + q.name + "' in the scene", ErrorContext{"", 0, "objects", {}});
    if (static_cast<int>(q.query_px.size()) != points_per_object_)
      throw Error("every object needs the same number of query points", ErrorContext{"", 0, "objects", {}});
    std::vector<cv::Point> mask_pixels;
    cv::findNonZero(q.mask, mask_pixels);
    for (const cv::Point& px : q.query_px) {
      bool relocated = false;
      const auto hit = sim::surface_point_near([&](int u, int v) { return env.locate_pixel(u, v); }, object, px.x, px.y,
                                               mask_pixels, relocated);
      if (!hit)
        throw Error("object '" + q.name + "' has no visible surface under its mask", ErrorContext{"", 0, "objects", {}});
      points_.push_back(*hit);
    }
  }
  push(env);
}

void OracleTracks::push(sim::SimEnv& env) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<float> xyz(points_.size() * 3);
  std::vector<uint8_t> visible(points_.size());
  for (size_t i = 0; i < points_.size(); ++i) {
    const sim::PointState s = env.point_state(points_[i].first, points_[i].second);
    for (int c = 0; c < 3; ++c) xyz[i * 3 + static_cast<size_t>(c)] = static_cast<float>(s.p_base[c]);
    visible[i] = s.visible ? 1 : 0;
  }
  frames_xyz_.push_back(std::move(xyz));
  frames_visible_.push_back(std::move(visible));
  ++stats_.frames;
  stats_.tracker_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void OracleTracks::push_missing() {
  if (frames_xyz_.empty()) throw Error("oracle tracks have no first frame", ErrorContext{"", {}, "tracker", {}});
  frames_xyz_.push_back(frames_xyz_.back());
  frames_visible_.emplace_back(points_.size(), uint8_t{0});
  ++stats_.missing_frames;
}

TrackHistory OracleTracks::copy(int64_t L) const {
  TrackHistory h;
  h.num_objects = num_objects_;
  h.points_per_object = points_per_object_;
  h.frames = L;
  const size_t P = points_.size();
  h.points.resize(P * static_cast<size_t>(L) * 3);
  h.visible.resize(P * static_cast<size_t>(L));
  for (size_t p = 0; p < P; ++p)  // [N, K, frames, 3], point p = n * K + k
    for (int64_t f = 0; f < L; ++f) {
      const size_t i = p * static_cast<size_t>(L) + static_cast<size_t>(f);
      for (int c = 0; c < 3; ++c) h.points[i * 3 + static_cast<size_t>(c)] = frames_xyz_[static_cast<size_t>(f)][p * 3 + static_cast<size_t>(c)];
      h.visible[i] = frames_visible_[static_cast<size_t>(f)][p];
    }
  return h;
}

TrackHistory OracleTracks::history(int64_t t) const {
  const int64_t L = std::min<int64_t>(published_frames(schedule_, t), static_cast<int64_t>(frames_xyz_.size()));
  return copy(L);
}

TrackHistory OracleTracks::all() const { return copy(static_cast<int64_t>(frames_xyz_.size())); }

}  // namespace histpol::runtime
