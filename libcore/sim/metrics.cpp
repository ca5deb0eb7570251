// Metric arithmetic. A trial is scored up to and including its first wrong decision: later
// decisions do not count (the paper's accumulated SR and AL imply this; see docs/metrics.md).
#include "libcore/sim/metrics.hpp"

#include <algorithm>
#include <cmath>

namespace histpol::sim {

Metrics compute_metrics(const std::vector<TrialResult>& trials) {
  Metrics m;
  m.trials = static_cast<int>(trials.size());
  if (trials.empty()) return m;
  std::vector<TrialDecisions> view;
  view.reserve(trials.size());
  for (const auto& t : trials) view.push_back({t.num_decisions, t.decisions, t.timed_out});
  // A trial is right at Dk only if it made D1..Dk right in order, so the right ones at Dk are the
  // trials that passed Dk: the accumulated SR, and summed over k, the leading lengths of AL.
  const DecisionSummary d = summarize_decisions(view);
  m.decisions_made = d.made;
  m.decisions_correct = d.correct;
  int leading_total = 0;
  for (const DecisionPointTally& p : d.points) {
    m.accumulated_sr.push_back(static_cast<double>(p.correct) / m.trials);
    leading_total += p.correct;
  }
  const auto successes = std::count_if(trials.begin(), trials.end(), [](const TrialResult& t) { return t.success; });
  m.sr = static_cast<double>(successes) / m.trials;
  m.da = m.decisions_made ? static_cast<double>(m.decisions_correct) / m.decisions_made : 0.0;
  m.al = static_cast<double>(leading_total) / m.trials;
  return m;
}

DecisionSummary summarize_decisions(const std::vector<TrialDecisions>& trials) {
  DecisionSummary s;
  for (const auto& t : trials) {
    if (static_cast<int>(s.points.size()) < t.num_decisions) s.points.resize(t.num_decisions);
    int leading = 0;
    bool ended_wrong = false;
    for (const auto& d : t.decisions) {
      if (d.index != leading + 1 || d.index > t.num_decisions) break;  // out of order: stop scoring
      DecisionPointTally& point = s.points[d.index - 1];
      ++point.made;
      ++s.made;
      if (!d.correct) {
        ++point.wrong_choices[d.choice];
        ended_wrong = true;
        break;
      }
      ++point.correct;
      ++s.correct;
      ++leading;
    }
    if (t.timed_out && !ended_wrong && leading < t.num_decisions) {
      ++s.points[leading].pending_at_time_out;
      ++s.pending_at_time_out;
    }
  }
  return s;
}

double DecisionSummary::da_time_outs_wrong() const {
  const int judged = made + pending_at_time_out;
  return judged ? static_cast<double>(correct) / judged : 0.0;
}

namespace {
// Per-axis mean and population standard deviation; both stay zero for no values.
void mean_and_sd(const std::vector<Vec3>& values, Vec3& mean, Vec3& sd) {
  mean = sd = Vec3::Zero();
  if (values.empty()) return;
  for (const Vec3& v : values) mean += v;
  mean /= static_cast<double>(values.size());
  for (const Vec3& v : values) sd += (v - mean).cwiseAbs2();
  sd = (sd / static_cast<double>(values.size())).cwiseSqrt();
}
}  // namespace

GraspSummary summarize_grasps(const std::vector<std::vector<GraspAttempt>>& attempts_per_trial) {
  GraspSummary g;
  std::vector<Vec3> first_mm;
  for (const auto& trial : attempts_per_trial) {
    if (trial.empty()) {
      ++g.trials_without_attempt;
      continue;
    }
    for (const GraspAttempt& a : trial) {
      ++g.attempts;
      if (a.grasped) ++g.grasped;
      if (a.assisted) ++g.assisted;
    }
    const GraspAttempt& first = trial.front();
    ++g.first_attempts;
    if (first.object < 0) continue;
    first_mm.push_back(1000.0 * first.offset_tcp_m);
    if (first.grasped) {
      ++g.first_grasped;
      if (first.assisted) ++g.first_assisted;
      continue;
    }
    const Vec3& p = first.offset_tcp_m;
    if (std::abs(p.x()) > GraspBox::kHalfX) ++g.first_out_x;
    if (std::abs(p.y()) > GraspBox::kHalfY) ++g.first_out_y;
    if (p.z() < GraspBox::kZMin || p.z() > GraspBox::kZMax) ++g.first_out_z;
    if (first.yaw_error_deg > kGraspMaxYawErrorDeg) ++g.first_out_yaw;
  }
  mean_and_sd(first_mm, g.first_mean_offset_mm, g.first_sd_offset_mm);
  return g;
}

PourSummary summarize_pours(const std::vector<std::vector<PourRecord>>& pours_per_trial) {
  PourSummary s;
  std::vector<Vec3> offsets_mm;
  int misses_measured = 0;
  for (const auto& trial : pours_per_trial) {
    if (trial.empty()) ++s.trials_without_pour;
    for (const PourRecord& p : trial) {
      ++s.pours;
      if (p.caught) {
        ++s.caught;
        ++s.caught_by[p.container];
      }
      if (p.container.empty()) continue;
      offsets_mm.push_back(1000.0 * p.offset_m);
      if (p.caught) continue;
      s.mean_miss_distance_mm += 1000.0 * std::max(0.0, p.offset_m.head<2>().norm() - p.opening_radius_m);
      ++misses_measured;
    }
  }
  if (misses_measured) s.mean_miss_distance_mm /= misses_measured;
  mean_and_sd(offsets_mm, s.mean_offset_mm, s.sd_offset_mm);
  return s;
}

PlacementSummary summarize_placements(const std::vector<std::vector<PlacementRecord>>& placements_per_trial) {
  PlacementSummary s;
  std::vector<double> distances_mm;
  for (const auto& trial : placements_per_trial)
    for (const PlacementRecord& p : trial) {
      ++s.placements;
      ++s.landed_on[p.support];
      if (p.support != "table") continue;
      ++s.on_table;
      if (!p.nearest.empty()) distances_mm.push_back(1000.0 * p.offset_m.head<2>().norm());
    }
  if (!distances_mm.empty()) {
    double sum = 0, sum2 = 0;
    for (double d : distances_mm) sum += d;
    s.table_mean_distance_mm = sum / distances_mm.size();
    for (double d : distances_mm) sum2 += (d - s.table_mean_distance_mm) * (d - s.table_mean_distance_mm);
    s.table_sd_distance_mm = std::sqrt(sum2 / distances_mm.size());
  }
  return s;
}

DipSummary summarize_dips(const std::vector<std::vector<DipRecord>>& dips_per_trial) {
  DipSummary s;
  std::vector<Vec3> missed_mm;
  for (const auto& trial : dips_per_trial) {
    if (!trial.empty()) ++s.trials_with_dip;
    for (const DipRecord& d : trial) {
      ++s.dips;
      if (d.loaded) {
        ++s.loaded;
        continue;
      }
      missed_mm.push_back(1000.0 * d.blade_m);
      if (std::abs(d.blade_m.x()) >= d.zone_m.x()) ++s.out_x;
      if (std::abs(d.blade_m.y()) >= d.zone_m.y()) ++s.out_y;
      if (d.blade_m.z() >= d.zone_m.z()) ++s.out_z;
    }
  }
  mean_and_sd(missed_mm, s.missed_mean_blade_mm, s.missed_sd_blade_mm);
  return s;
}

double chance_decision_accuracy(const std::vector<int>& options) {
  double reach = 1.0, made = 0.0, correct = 0.0;
  for (int n : options) {
    made += reach;
    reach /= std::max(1, n);
    correct += reach;
  }
  return made > 0 ? correct / made : 0.0;
}

}  // namespace histpol::sim
