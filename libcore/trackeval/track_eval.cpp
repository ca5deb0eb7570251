// Re-renders ground truth frame by frame and scores every tracked point.
#include "libcore/trackeval/track_eval.hpp"

#include <algorithm>
#include <cmath>

#include "formats/store/store.hpp"
#include "libcore/base/error.hpp"
#include "libcore/perception/track_file.hpp"
#include "libcore/perception/track_stage.hpp"
#include "libcore/sim/ground_truth.hpp"

namespace histpol::trackeval {
namespace fs = std::filesystem;

namespace {
constexpr double kPixelThresholds[5] = {1, 2, 4, 8, 16};
constexpr double kCmThresholds[3] = {0.01, 0.02, 0.04};

// The mean of object n's K tracked points at frame t (base frame).
Eigen::Vector3d track_mean(const perception::TrackSet& tracks, int n, int t) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int k = 0; k < tracks.points_per_object; ++k) {
    const size_t i = tracks.index(n, k, t);
    sum += Eigen::Vector3d(tracks.points[i * 3], tracks.points[i * 3 + 1], tracks.points[i * 3 + 2]);
  }
  return sum / std::max(1, tracks.points_per_object);
}

// Index (into `candidates`) of the position nearest `p` in the base-frame xy plane.
size_t nearest_xy(const Eigen::Vector3d& p, const std::vector<Eigen::Vector3d>& candidates) {
  size_t best = 0;
  for (size_t i = 1; i < candidates.size(); ++i)
    if ((candidates[i] - p).head<2>().norm() < (candidates[best] - p).head<2>().norm()) best = i;
  return best;
}

// The containment check of one episode; episodes = 0 when it has no tracked toy or < 2 boxes.
ContainmentCounts check_containment(const perception::TrackSet& tracks, const sim::GroundTruthEpisode& gt,
                                    const std::string& episode) {
  ContainmentCounts c;
  const auto toy_track = std::find(tracks.objects.begin(), tracks.objects.end(), "toy");
  const int toy = gt.find("toy");
  if (toy_track == tracks.objects.end() || toy < 0 || tracks.frames == 0) return c;
  std::vector<int> boxes;
  for (int i = 0; i < gt.num_objects(); ++i)
    if (gt.object(i).name.rfind("box_", 0) == 0) boxes.push_back(i);
  if (boxes.size() < 2) return c;
  const int t = tracks.robot_start_index > 0 ? static_cast<int>(std::min<int64_t>(tracks.robot_start_index, tracks.frames - 1))
                                             : tracks.frames - 1;
  std::vector<Eigen::Vector3d> true_boxes, box_tracks;
  bool all_boxes_tracked = true;
  for (int b : boxes) {
    true_boxes.push_back(gt.object_pose(t, b).translation());
    const auto it = std::find(tracks.objects.begin(), tracks.objects.end(), gt.object(b).name);
    if (it == tracks.objects.end()) all_boxes_tracked = false;
    else box_tracks.push_back(track_mean(tracks, static_cast<int>(it - tracks.objects.begin()), t));
  }
  const size_t holder = nearest_xy(gt.object_pose(t, toy).translation(), true_boxes);
  const Eigen::Vector3d tracked_toy = track_mean(tracks, static_cast<int>(toy_track - tracks.objects.begin()), t);
  c.episodes = 1;
  c.toy_in_correct_box = nearest_xy(tracked_toy, true_boxes) == holder;
  c.toy_at_correct_box_track = c.toy_in_correct_box && all_boxes_tracked && nearest_xy(tracked_toy, box_tracks) == holder;
  if (!c.toy_in_correct_box) c.wrong.push_back(episode);
  return c;
}
}  // namespace

void ContainmentCounts::add(const ContainmentCounts& o) {
  episodes += o.episodes;
  toy_in_correct_box += o.toy_in_correct_box;
  toy_at_correct_box_track += o.toy_at_correct_box_track;
  wrong.insert(wrong.end(), o.wrong.begin(), o.wrong.end());
}

nlohmann::json ContainmentCounts::to_json() const {
  return {{"episodes", episodes}, {"toy_in_correct_box", toy_in_correct_box},
          {"toy_at_correct_box_track", toy_at_correct_box_track}, {"wrong_episodes", wrong}};
}

void Counts::add(const Counts& o) {
  frames_points += o.frames_points;
  gt_visible += o.gt_visible;
  occlusion_correct += o.occlusion_correct;
  for (int i = 0; i < 3; ++i) within_cm[i] += o.within_cm[i];
  for (int i = 0; i < 5; ++i) {
    pts_within[i] += o.pts_within[i];
    true_positive[i] += o.true_positive[i];
    false_positive[i] += o.false_positive[i];
  }
}

Metrics Metrics::from(const Counts& c) {
  Metrics m;
  m.points = c.frames_points;
  const double vis = std::max<int64_t>(1, c.gt_visible);
  m.within_1cm = c.within_cm[0] / vis;
  m.within_2cm = c.within_cm[1] / vis;
  m.within_4cm = c.within_cm[2] / vis;
  for (int i = 0; i < 5; ++i) {
    m.apd_3d += c.pts_within[i] / vis / 5;
    m.aj_3d += static_cast<double>(c.true_positive[i]) / std::max<int64_t>(1, c.gt_visible + c.false_positive[i]) / 5;
  }
  m.oa = static_cast<double>(c.occlusion_correct) / std::max<int64_t>(1, c.frames_points);
  return m;
}

nlohmann::json Metrics::to_json() const {
  return {{"within_1cm", within_1cm}, {"within_2cm", within_2cm}, {"within_4cm", within_4cm}, {"APD_3D", apd_3d},
          {"OA", oa}, {"AJ_3D", aj_3d}, {"point_frames", points}};
}

nlohmann::json EvalReport::to_json() const {
  nlohmann::json j;
  j["episodes"] = episodes;
  j["untracked_points"] = untracked_points;
  j["total"] = Metrics::from(total).to_json();
  for (const auto& [k, c] : by_task) j["by_task"][k] = Metrics::from(c).to_json();
  for (const auto& [k, c] : by_object) j["by_object"][k] = Metrics::from(c).to_json();
  for (const auto& [k, c] : containment) j["containment"][k] = c.to_json();
  return j;
}

EvalReport evaluate_tracks(const EvalOptions& o) {
  EvalReport report;
  const store::Store st = store::Store::open(o.store);
  const auto names = o.episodes.empty() ? st.episode_names() : o.episodes;
  for (const auto& name : names) {
    const store::Episode ep = st.episode(name);
    const perception::TrackSet tracks = perception::read_tracks(perception::track_file_path(ep.dir(), o.variant));
    const fs::path gt_dir = perception::ground_truth_dir_for(o.ground_truth, ep.meta().source, name);
    sim::GroundTruthEpisode gt = sim::GroundTruthEpisode::load(gt_dir);
    if (gt.num_frames() != tracks.frames)
      throw Error("ground truth has " + std::to_string(gt.num_frames()) + " frames, tracks " + std::to_string(tracks.frames),
                  ErrorContext{gt_dir.string(), {}, {}, "evaluate the store ingested from this recording"});
    const auto& cam = gt.camera();
    // TAPVid-3D evaluates with intrinsics rescaled so the short side is 256 px.
    const double s = 256.0 / std::min(cam.width, cam.height);
    const double focal = std::sqrt(cam.fx * s * cam.fy * s);
    struct Identity {
      int object = -1;
      Eigen::Vector3d local;
      std::string key;
    };
    std::vector<Identity> ids;
    const int N = tracks.num_objects(), K = tracks.points_per_object;
    for (int n = 0; n < N; ++n)
      for (int k = 0; k < K; ++k) {
        Identity id;
        const size_t q = (static_cast<size_t>(n) * K + k) * 2;
        const int u = static_cast<int>(std::lround(tracks.query_px[q])), v = static_cast<int>(std::lround(tracks.query_px[q + 1]));
        if (auto hit = gt.locate_pixel(0, u, v)) {
          id.object = hit->first;
          id.local = hit->second;
          id.key = ep.meta().task + "/" + gt.object(hit->first).name;
        } else {
          ++report.untracked_points;
        }
        ids.push_back(id);
      }
    Counts episode;
    for (int t = 0; t < tracks.frames; ++t) {
      for (int n = 0; n < N; ++n)
        for (int k = 0; k < K; ++k) {
          const Identity& id = ids[static_cast<size_t>(n) * K + k];
          if (id.object < 0) continue;
          const sim::PointState truth = gt.point_state(t, id.object, id.local);
          const size_t i = tracks.index(n, k, t);
          const Eigen::Vector3d pred(tracks.points[i * 3], tracks.points[i * 3 + 1], tracks.points[i * 3 + 2]);
          const double err = (pred - truth.p_base).norm();
          const bool pred_vis = tracks.visible[i] != 0;
          Counts c;
          c.frames_points = 1;
          c.occlusion_correct = pred_vis == truth.visible;
          if (truth.visible) {
            c.gt_visible = 1;
            for (int h = 0; h < 3; ++h) c.within_cm[h] = err < kCmThresholds[h];
          }
          for (int h = 0; h < 5; ++h) {
            const double thr = kPixelThresholds[h] * std::abs(truth.p_cam.z()) / focal;
            const bool within = err < thr;
            if (truth.visible) c.pts_within[h] = within;
            c.true_positive[h] = truth.visible && pred_vis && within;
            c.false_positive[h] = pred_vis && (!truth.visible || !within);
          }
          episode.add(c);
          report.by_object[id.key].add(c);
        }
    }
    if (const ContainmentCounts c = check_containment(tracks, gt, name); c.episodes > 0) report.containment[ep.meta().task].add(c);
    report.by_task[ep.meta().task].add(episode);
    report.total.add(episode);
    ++report.episodes;
  }
  return report;
}

}  // namespace histpol::trackeval
