// Open-loop grasp targets: find the demonstrated closings and score the predictions of them.
#include "trainers/src/grasp_targets.hpp"

#include <algorithm>
#include <cmath>
#include <map>

namespace histpol::trainers {
namespace {

constexpr int kWidth = 9;  // the gripper's index in an action

GraspTargetError error_of(const std::vector<std::array<double, 3>>& errors) {
  GraspTargetError e;
  e.predictions = static_cast<int64_t>(errors.size());
  if (errors.empty()) return e;
  const double n = static_cast<double>(errors.size());
  for (const auto& d : errors)
    for (int a = 0; a < 3; ++a) e.bias_m[a] += d[a] / n;
  std::vector<double> horizontal;
  int64_t within = 0;
  for (const auto& d : errors) {
    for (int a = 0; a < 3; ++a) e.sd_m[a] += (d[a] - e.bias_m[a]) * (d[a] - e.bias_m[a]) / n;
    horizontal.push_back(std::hypot(d[0], d[1]));
    if (horizontal.back() <= 0.015) ++within;
  }
  for (double& s : e.sd_m) s = std::sqrt(s);
  std::nth_element(horizontal.begin(), horizontal.begin() + horizontal.size() / 2, horizontal.end());
  e.median_horizontal_m = horizontal[horizontal.size() / 2];
  e.within_15mm = static_cast<double>(within) / n;
  return e;
}

}  // namespace

nlohmann::json GraspTargetError::to_json() const {
  return {{"predictions", predictions}, {"bias_m", bias_m}, {"sd_m", sd_m}, {"median_horizontal_m", median_horizontal_m}, {"within_15mm", within_15mm}};
}

nlohmann::json GraspTargetSummary::to_json() const {
  return {{"closings", closings},
          {"episodes", episodes},
          {"same_step", same_step.to_json()},
          {"predicted_close", predicted_close.to_json()},
          {"first_same_step", first_same_step.to_json()},
          {"first_predicted_close", first_predicted_close.to_json()},
          {"first_near", first_near.to_json()},
          {"first_far", first_far.to_json()},
          {"from_start", from_start.to_json()},
          {"from_start_predicted_close", from_start_predicted_close.to_json()}};
}

void GraspTargets::add(const std::string& episode, int64_t frame, bool episode_start, const double* pred, const double* target) {
  const auto width = [](const double* chunk, int k) { return chunk[k * 10 + kWidth]; };
  for (int k = 2; k < horizon_; ++k) {
    const bool falls = width(target, k) < width(target, k - 1) - kCloseDropM;
    const bool fell_before = width(target, k - 1) < width(target, k - 2) - kCloseDropM;
    if (!falls || fell_before) continue;
    bool still = true;
    for (int j = k; j <= std::min(k + 3, horizon_ - 1); ++j)
      still = still && std::hypot(target[j * 10] - target[(k - 1) * 10], target[j * 10 + 1] - target[(k - 1) * 10 + 1],
                                  target[j * 10 + 2] - target[(k - 1) * 10 + 2]) <= kStillM;
    if (!still) continue;
    Prediction p;
    p.episode = episode;
    p.closing_frame = frame + k;
    p.lead = k;
    p.from_start = episode_start;
    for (int a = 0; a < 3; ++a) p.same_step_m[a] = pred[k * 10 + a] - target[k * 10 + a];
    const double open_m = width(target, k - 1);
    for (int j = 0; j < horizon_ && !p.closes; ++j) {
      if (width(pred, j) >= open_m - kPredictedCloseM) continue;
      p.closes = true;
      for (int a = 0; a < 3; ++a) p.at_close_m[a] = pred[j * 10 + a] - target[k * 10 + a];
    }
    predictions_.push_back(p);
    return;  // one closing per chunk: two grasps are never 2 s apart
  }
}

GraspTargetSummary GraspTargets::summary() const {
  std::map<std::string, int64_t> first_closing;
  std::map<std::pair<std::string, int64_t>, bool> closings;
  for (const auto& p : predictions_) {
    closings[{p.episode, p.closing_frame}] = true;
    const auto it = first_closing.find(p.episode);
    if (it == first_closing.end() || p.closing_frame < it->second) first_closing[p.episode] = p.closing_frame;
  }
  std::vector<std::array<double, 3>> same, at_close, first_same, first_at_close, start, start_at_close, near, far;
  for (const auto& p : predictions_) {
    const bool first = p.closing_frame == first_closing.at(p.episode);
    same.push_back(p.same_step_m);
    const bool from_start = first && p.from_start;
    if (first) first_same.push_back(p.same_step_m);
    if (first) (p.lead < horizon_ / 2 ? near : far).push_back(p.same_step_m);
    if (from_start) start.push_back(p.same_step_m);
    if (!p.closes) continue;
    at_close.push_back(p.at_close_m);
    if (first) first_at_close.push_back(p.at_close_m);
    if (from_start) start_at_close.push_back(p.at_close_m);
  }
  GraspTargetSummary s;
  s.closings = static_cast<int64_t>(closings.size());
  s.episodes = static_cast<int64_t>(first_closing.size());
  s.same_step = error_of(same);
  s.predicted_close = error_of(at_close);
  s.first_same_step = error_of(first_same);
  s.first_predicted_close = error_of(first_at_close);
  s.first_near = error_of(near);
  s.first_far = error_of(far);
  s.from_start = error_of(start);
  s.from_start_predicted_close = error_of(start_at_close);
  return s;
}

}  // namespace histpol::trainers
