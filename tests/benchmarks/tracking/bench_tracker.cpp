// Online tracker update latency on a real store episode, frames decoded beforehand, one thread:
//   bench_tracker STORE EPISODE GROUND_TRUTH_DIR [OBJECTS=6] [K=5] [FRAMES=200] [depth=0] [occluder=0]
//                 [contact=0] [support=0] [color=0] [search=0]
// `depth=0` turns off the depth side (ICP, depth checks, gripper prediction), the others the hand
// prediction, contact/containment, the support prior, the colour re-detection and the nearby
// depth search for departed objects, to measure what each costs.
// Objects come from the ground-truth masks, repeated cyclically to reach OBJECTS.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>

#include "formats/store/store.hpp"
#include "libcore/perception/object_selection.hpp"
#include "libcore/perception/point_sampling.hpp"
#include "libcore/perception/point_tracker.hpp"

using namespace histpol;

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: bench_tracker STORE EPISODE GROUND_TRUTH_DIR [OBJECTS] [K] [FRAMES]\n");
    return 2;
  }
  const int objects = argc > 4 ? std::atoi(argv[4]) : 6, K = argc > 5 ? std::atoi(argv[5]) : 5;
  const int max_frames = argc > 6 ? std::atoi(argv[6]) : 200;
  const store::Store st = store::Store::open(argv[1]);
  const store::Episode ep = st.episode(argv[2]);
  const std::string serial = ep.meta().cameras.front().serial;
  const store::CameraInfo& cam = ep.camera(serial);
  const int frames = static_cast<int>(std::min<int64_t>(max_frames, ep.num_frames()));
  std::vector<cv::Mat> colors, depths;
  for (int i = 0; i < frames; ++i) colors.push_back(ep.color(serial, i)), depths.push_back(ep.depth(serial, i));
  const auto masks = perception::ground_truth_masks(argv[3]);
  std::vector<perception::TrackQuery> queries;
  perception::SamplingOptions sampling;
  sampling.points_per_object = K;
  for (int n = 0; n < objects; ++n) {
    const auto& m = masks[static_cast<size_t>(n) % masks.size()];
    sampling.seed = static_cast<uint64_t>(n);
    queries.push_back({m.name + "_" + std::to_string(n), m.mask, perception::sample_points(m.mask, depths[0], sampling, m.name)});
  }
  perception::TrackerOptions options;
  for (int a = 7; a < argc; ++a) {
    const std::string kv = argv[a];
    if (kv == "depth=0") options.depth_icp = false, options.gripper_hypothesis = false;
    else if (kv == "occluder=0") options.occluder_hypothesis = false;
    else if (kv == "contact=0") options.contact_motion = false;
    else if (kv == "support=0") options.support_prior = false;
    else if (kv == "color=0") options.color_redetect = false;
    else if (kv == "search=0") options.depth_search = false;
    else {
      std::fprintf(stderr, "unknown option %s (depth=0 occluder=0 contact=0 support=0 color=0 search=0)\n", kv.c_str());
      return 2;
    }
  }
  perception::OnlineTracker tracker(options, geometry::PinholeCamera::from_K(cam.K, cam.width, cam.height), cam.depth_scale);
  // Thread CPU time as well as wall time: on a loaded machine the wall clock includes waiting.
  auto cpu_ms = [] {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
  };
  std::vector<double> ms, cpu;
  for (int i = 0; i < frames; ++i) {
    const perception::TrackerFrame f{colors[static_cast<size_t>(i)], depths[static_cast<size_t>(i)], ep.T_base_cam(serial, i), ep.tcp_pose(i)};
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = cpu_ms();
    if (i == 0) tracker.start(f, queries);
    else tracker.update(f);
    if (i > 0) ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (i > 0) cpu.push_back(cpu_ms() - c0);
  }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu.begin(), cpu.end());
  double cpu_mean = 0;
  for (double v : cpu) cpu_mean += v / cpu.size();
  double mean = 0;
  for (double v : ms) mean += v / ms.size();
  std::printf("online update, %dx%d, %d objects x %d points, %zu frames: median %.2f ms, p90 %.2f ms, mean %.2f ms (%.0f frames/s)\n",
              cam.width, cam.height, objects, K, ms.size(), ms[ms.size() / 2], ms[ms.size() * 9 / 10], mean, 1000.0 / mean);
  std::printf("  thread CPU time: median %.2f ms, p90 %.2f ms, mean %.2f ms\n", cpu[cpu.size() / 2], cpu[cpu.size() * 9 / 10], cpu_mean);
  return 0;
}
