// Where the tracker loses objects: runs the 3D (or 2D) tracker on store episodes recorded by the
// simulator and prints, per object, its within-2-cm share and a per-frame timeline against the
// ground truth, so failures can be tied to moments of the episode (a shuffle, a pour).
//   track_diagnose STORE [EPISODE|all] [key=value ...]
// Keys set TrackerOptions fields (see parse_option); dump=DIR dump_from=F dump_to=F also write
// those frames with the tracked points (circles, filled when visible) and the true ones (crosses);
// focus=NAME prints that object's mean error per frame. Timeline, one character per frame:
//   ' ' no point of the object visible in the ground truth   '.' every visible point within 2 cm
//   '1'..'9' that many visible points off by more than 2 cm   lower-case 'l' prefix: object lost
// Frames are grouped by 10 with '|'.
#include <cstdio>
#include <cstdlib>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "formats/store/store.hpp"
#include "libcore/perception/object_selection.hpp"
#include "libcore/perception/point_sampling.hpp"
#include "libcore/perception/point_tracker.hpp"
#include "libcore/perception/track_stage.hpp"
#include "libcore/sim/ground_truth.hpp"

using namespace histpol;

namespace {

bool parse_option(perception::TrackerOptions& o, const std::string& kv) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos) return false;
  const std::string k = kv.substr(0, eq);
  const double v = std::atof(kv.c_str() + eq + 1);
  if (k == "tracker") o.kind = perception::parse_tracker(kv.substr(eq + 1));
  else if (k == "support_points") o.support_points = static_cast<int>(v);
  else if (k == "inlier_m") o.inlier_m = v;
  else if (k == "ransac_iterations") o.ransac_iterations = static_cast<int>(v);
  else if (k == "velocity_damping") o.velocity_damping = v;
  else if (k == "redetect_every") o.redetect_every = static_cast<int>(v);
  else if (k == "redetect_min_inliers") o.redetect_min_inliers = static_cast<int>(v);
  else if (k == "keyframe_anchoring") o.keyframe_anchoring = v != 0;
  else if (k == "max_step_m") o.max_step_m = v;
  else if (k == "gripper") o.gripper_hypothesis = v != 0;
  else if (k == "icp") o.depth_icp = v != 0;
  else if (k == "surface_points") o.surface_points = static_cast<int>(v);
  else if (k == "icp_iterations") o.icp_iterations = static_cast<int>(v);
  else if (k == "depth_min_support") o.depth_min_support = static_cast<int>(v);
  else if (k == "depth_min_fraction") o.depth_min_fraction = v;
  else if (k == "contact") o.contact_motion = v != 0;
  else if (k == "support") o.support_prior = v != 0;
  else if (k == "twin_radius") o.twin_redetect_radius_m = v;
  else if (k == "max_fall_m") o.max_fall_m = v;
  else if (k == "occluder") o.occluder_hypothesis = v != 0;
  else if (k == "contact_m") o.contact_m = v;
  else if (k == "color") o.color_redetect = v != 0;
  else if (k == "depth_search") o.depth_search = v != 0;
  else if (k == "depth_search_m") o.depth_search_m = v;
  else return false;
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: track_diagnose STORE [EPISODE|all] [key=value ...]\n");
    return 2;
  }
  perception::TrackerOptions opt;
  std::string dump, focus;
  int dump_from = 0, dump_to = -1;
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("dump=", 0) == 0) dump = a.substr(5);
    else if (a.rfind("focus=", 0) == 0) focus = a.substr(6);
    else if (a.rfind("dump_from=", 0) == 0) dump_from = std::atoi(a.c_str() + 10);
    else if (a.rfind("dump_to=", 0) == 0) dump_to = std::atoi(a.c_str() + 8);
    else if (!parse_option(opt, a)) {
      std::fprintf(stderr, "unknown option %s\n", argv[i]);
      return 2;
    }
  }
  const store::Store st = store::Store::open(argv[1]);
  std::vector<std::string> names = st.episode_names();
  if (argc > 2 && std::string(argv[2]) != "all") names = {argv[2]};
  int64_t all_visible = 0, all_ok = 0;
  int containment_ok = 0, containment_n = 0;
  for (const std::string& name : names) {
    const store::Episode ep = st.episode(name);
    const std::string serial = ep.meta().cameras.front().serial;
    const store::CameraInfo& cam = ep.camera(serial);
    const auto gt_dir = perception::ground_truth_dir_for({}, ep.meta().source, name);
    sim::GroundTruthEpisode gt = sim::GroundTruthEpisode::load(gt_dir);
    const cv::Mat depth0 = ep.depth(serial, 0);
    std::vector<perception::TrackQuery> queries;
    for (const auto& m : perception::ground_truth_masks(gt_dir))
      queries.push_back({m.name, m.mask, perception::sample_points(m.mask, depth0, {}, m.name)});
    perception::OnlineTracker tracker(opt, geometry::PinholeCamera::from_K(cam.K, cam.width, cam.height), cam.depth_scale);
    const int T = static_cast<int>(ep.num_frames()), N = static_cast<int>(queries.size());
    // Identity of each query point on a simulated object.
    std::vector<std::vector<std::pair<int, sim::Vec3>>> ids(static_cast<size_t>(N));
    for (int n = 0; n < N; ++n)
      for (const cv::Point& p : queries[static_cast<size_t>(n)].query_px) {
        auto hit = gt.locate_pixel(0, p.x, p.y);
        ids[static_cast<size_t>(n)].push_back(hit ? *hit : std::pair<int, sim::Vec3>{-1, {}});
      }
    std::vector<std::string> line(static_cast<size_t>(N));
    std::vector<int64_t> visible(static_cast<size_t>(N)), ok(static_cast<size_t>(N));
    std::string containment;
    for (int t = 0; t < T; ++t) {
      const cv::Mat color = ep.color(serial, t), depth = t == 0 ? depth0 : ep.depth(serial, t);
      const perception::TrackerFrame f{color, depth, ep.T_base_cam(serial, t), ep.tcp_pose(t)};
      const perception::FrameTracks out = t == 0 ? tracker.start(f, queries) : tracker.update(f);
      const bool dumping = !dump.empty() && t >= dump_from && t <= dump_to;
      cv::Mat canvas = dumping ? color.clone() : cv::Mat();
      const geometry::PinholeCamera pin = geometry::PinholeCamera::from_K(cam.K, cam.width, cam.height);
      for (int n = 0; n < N; ++n) {
        int vis = 0, bad = 0, pred_vis = 0;
        for (size_t k = 0; k < ids[static_cast<size_t>(n)].size(); ++k) {
          const auto& [object, local] = ids[static_cast<size_t>(n)][k];
          if (object < 0) continue;
          const sim::PointState truth = gt.point_state(t, object, local);
          pred_vis += out.visible[static_cast<size_t>(n)][k];
          if (dumping) {
            static const cv::Scalar colors[] = {{60, 180, 255}, {80, 220, 80}, {255, 120, 60}, {200, 80, 220}, {40, 220, 220}, {220, 200, 40}};
            const cv::Scalar c = colors[n % 6];
            const Eigen::Vector2d uv = pin.project(out.points_cam[static_cast<size_t>(n)][k]);
            cv::circle(canvas, {static_cast<int>(uv.x()), static_cast<int>(uv.y())}, 4, c,
                       out.visible[static_cast<size_t>(n)][k] ? cv::FILLED : 1);
            cv::drawMarker(canvas, {static_cast<int>(truth.u), static_cast<int>(truth.v)}, c,
                           truth.visible ? cv::MARKER_CROSS : cv::MARKER_TILTED_CROSS, 8);
          }
          if (!truth.visible) continue;
          ++vis;
          bad += (out.points_base[static_cast<size_t>(n)][k] - truth.p_base).norm() >= 0.02;
        }
        if (!focus.empty() && queries[static_cast<size_t>(n)].name == focus) {
          // Mean error (cm) and its base-frame direction, per frame: of the visible points, or of
          // all points while none is visible ("hidden": where the track says the object is).
          Eigen::Vector3d mean = Eigen::Vector3d::Zero();
          int used = 0;
          for (size_t k = 0; k < ids[static_cast<size_t>(n)].size(); ++k) {
            const auto& [object, local] = ids[static_cast<size_t>(n)][k];
            if (object < 0) continue;
            const sim::PointState truth = gt.point_state(t, object, local);
            if (truth.visible || vis == 0) mean += out.points_base[static_cast<size_t>(n)][k] - truth.p_base, ++used;
          }
          mean *= 100.0 / std::max(1, used);
          std::printf("  %s #%d err %.1f cm (x %.1f y %.1f z %.1f) shown %d/%d%s\n", focus.c_str(), t, mean.norm(), mean.x(),
                      mean.y(), mean.z(), pred_vis, vis, vis == 0 ? " hidden" : "");
        }
        visible[static_cast<size_t>(n)] += vis;
        ok[static_cast<size_t>(n)] += vis - bad;
        char c = vis == 0 ? ' ' : bad == 0 ? '.' : static_cast<char>('0' + std::min(bad, 9));
        if (vis > 0 && pred_vis == 0 && c == '.') c = ',';       // right but flagged invisible
        if (vis > 0 && pred_vis == 0 && c != ',') c = static_cast<char>('a' + std::min(bad, 9) - 1);  // lost
        if (t % 10 == 0) line[static_cast<size_t>(n)] += '|';
        line[static_cast<size_t>(n)] += c;
      }
      if (t == std::min<int64_t>(ep.meta().robot_start_index, T - 1) && gt.find("toy") >= 0) {
        // Containment at the robot's start (as track-eval's toy_in_correct_box): which box the
        // toy's track ends nearest, against the box that holds it.
        int toy_track = -1;
        for (int n = 0; n < N; ++n) toy_track = queries[static_cast<size_t>(n)].name == "toy" ? n : toy_track;
        Eigen::Vector3d toy = Eigen::Vector3d::Zero();
        for (const Eigen::Vector3d& p : out.points_base[static_cast<size_t>(toy_track)]) toy += p / out.points_base[static_cast<size_t>(toy_track)].size();
        const Eigen::Vector3d truth = gt.object_pose(t, gt.find("toy")).translation();
        int holder = -1, nearest = -1;
        double holder_d = 1e9, nearest_d = 1e9;
        for (int b = 0; b < gt.num_objects(); ++b) {
          if (gt.object(b).name.rfind("box_", 0) != 0) continue;
          const Eigen::Vector3d c = gt.object_pose(t, b).translation();
          if ((c - truth).head<2>().norm() < holder_d) holder_d = (c - truth).head<2>().norm(), holder = b;
          if ((c - toy).head<2>().norm() < nearest_d) nearest_d = (c - toy).head<2>().norm(), nearest = b;
        }
        containment = holder == nearest ? "toy in correct box" : "toy in WRONG box";
        containment += " (off " + std::to_string(static_cast<int>(100 * (toy - truth).head<2>().norm())) + " cm)";
      }
      if (dumping) {
        cv::putText(canvas, name + " #" + std::to_string(t), {5, 16}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255});
        cv::imwrite(dump + "/" + name + "_" + std::to_string(t) + ".png", canvas);
      }
    }
    std::printf("%s %s (%d frames, robot from %lld) %s\n", ep.meta().task.c_str(), name.c_str(), T,
                static_cast<long long>(ep.meta().robot_start_index), containment.c_str());
    containment_ok += containment.rfind("toy in correct", 0) == 0;
    containment_n += !containment.empty();
    for (int n = 0; n < N; ++n) {
      all_visible += visible[static_cast<size_t>(n)];
      all_ok += ok[static_cast<size_t>(n)];
      std::printf("  %-12s %5.1f%% %s\n", queries[static_cast<size_t>(n)].name.c_str(),
                  100.0 * ok[static_cast<size_t>(n)] / std::max<int64_t>(1, visible[static_cast<size_t>(n)]),
                  line[static_cast<size_t>(n)].c_str());
    }
  }
  std::printf("total within 2 cm: %.1f%%\n", 100.0 * all_ok / std::max<int64_t>(1, all_visible));
  if (containment_n > 0) std::printf("toy in correct box: %d of %d\n", containment_ok, containment_n);
  return 0;
}
