// The tracker on an analytic scene with a moving, turning plate and an occluding bar:
// accuracy of visible points, occlusion flags, re-acquisition, the 2D ablation's weakness,
// online/offline equality and the EE variant.
#include "libcore/perception/point_tracker.hpp"

#include <gtest/gtest.h>

#include "libcore/perception/point_sampling.hpp"
#include "tests/libcore/perception/synthetic_scene.hpp"

using namespace histpol;
using namespace histpol::perception;

namespace {

struct RunResult {
  double within_2cm = 0;       // among truly visible (point, frame) pairs
  double occluded_flagged = 0;  // among truly occluded pairs, fraction flagged invisible
  double reacquired = 0;        // after the occlusion, fraction of visible pairs flagged visible
  std::vector<FrameTracks> frames;
};

// `held`: the plate is in the gripper (the TCP pose follows it); `gripper`: the tracker uses it;
// `depth_search`: a lost object that left its pose is searched for nearby on the depth.
RunResult run(TrackerKind kind, const test::SyntheticScene& scene, bool held = false, bool gripper = true,
              bool depth_search = true) {
  TrackerOptions opt;
  opt.kind = kind;
  opt.gripper_hypothesis = gripper;
  opt.depth_search = depth_search;
  OnlineTracker tracker(opt, scene.camera(), 1000.0);
  cv::Mat color, depth, mask;
  scene.render(0, color, depth, &mask);
  SamplingOptions sampling;
  sampling.points_per_object = 8;
  const auto px = sample_points(mask, depth, sampling, "plate");
  std::vector<Eigen::Vector3d> local;
  for (const auto& p : px) local.push_back(scene.plate_point_local(p.x, p.y));
  RunResult r;
  int visible = 0, good = 0, occluded = 0, flagged = 0, after = 0, after_visible = 0;
  for (int f = 0; f < scene.frames; ++f) {
    if (f > 0) scene.render(f, color, depth);
    Pose7 tcp;
    tcp << 0.5, 0, 0.3, 1, 0, 0, 0;
    if (held) tcp = matrix_to_pose7(scene.plate_pose(f) * pose7_to_matrix(tcp));
    const TrackerFrame frame{color, depth, scene.T_base_cam(), tcp};
    r.frames.push_back(f == 0 ? tracker.start(frame, {{"plate", mask, px}}) : tracker.update(frame));
    if (kind == TrackerKind::kEndEffector) continue;
    for (size_t k = 0; k < px.size(); ++k) {
      const bool truly_visible = scene.plate_point_visible(local[k], f);
      const double err = (r.frames.back().points_base[0][k] - scene.plate_point_base(local[k], f)).norm();
      const bool flagged_visible = r.frames.back().visible[0][k];
      if (truly_visible) ++visible, good += err < 0.02;
      else ++occluded, flagged += !flagged_visible;
      if (f >= scene.occlusion_end + 3 && truly_visible) ++after, after_visible += flagged_visible;
    }
  }
  r.within_2cm = visible ? static_cast<double>(good) / visible : 0;
  r.occluded_flagged = occluded ? static_cast<double>(flagged) / occluded : 1;
  r.reacquired = after ? static_cast<double>(after_visible) / after : 0;
  return r;
}

}  // namespace

TEST(Tracker, FollowsAMovingObjectThroughAnOcclusionAndReacquiresIt) {
  const test::SyntheticScene scene;
  const RunResult r = run(TrackerKind::k3d, scene);
  EXPECT_GE(r.within_2cm, 0.9) << "visible points within 2 cm";
  EXPECT_GE(r.occluded_flagged, 0.8) << "points under the bar are flagged invisible";
  EXPECT_GE(r.reacquired, 0.9) << "points are visible again once the bar has passed";
}

TEST(Tracker, HeldObjectFollowsTheGripperThroughJerkyMotion) {
  // The plate jerks back and forth (constant velocity mispredicts every frame) and is covered:
  // held in the gripper, the end effector's motion carries its prediction. (The depth search
  // for departed objects also finds it, a frame late; it is off here to isolate the prediction.)
  test::SyntheticScene scene;
  scene.shake_m = 0.03;
  const RunResult with = run(TrackerKind::k3d, scene, true, true, false);
  const RunResult without = run(TrackerKind::k3d, scene, true, false, false);
  EXPECT_GE(with.within_2cm, 0.9) << "without the gripper's motion: " << without.within_2cm;
  EXPECT_GT(with.within_2cm, without.within_2cm + 0.3);
}

TEST(Tracker, TwoDimensionalAblationLosesPointsUnderOcclusion) {
  const test::SyntheticScene scene;
  const RunResult r3 = run(TrackerKind::k3d, scene);
  const RunResult r2 = run(TrackerKind::k2d, scene);
  EXPECT_LT(r2.within_2cm, r3.within_2cm) << "without an object model, occluded points drift or stall";
}

TEST(Tracker, OnlineUpdatesEqualARepeatedRun) {
  // Offline tracking is the online API in a loop: two runs must agree bit for bit.
  const test::SyntheticScene scene;
  const RunResult a = run(TrackerKind::k3d, scene), b = run(TrackerKind::k3d, scene);
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (size_t f = 0; f < a.frames.size(); ++f)
    for (size_t k = 0; k < a.frames[f].points_base[0].size(); ++k) {
      EXPECT_EQ(a.frames[f].points_base[0][k], b.frames[f].points_base[0][k]);
      EXPECT_EQ(a.frames[f].visible[0][k], b.frames[f].visible[0][k]);
    }
}

TEST(Tracker, EndEffectorPointsFollowTheTcpExactly) {
  const test::SyntheticScene scene;
  const RunResult r = run(TrackerKind::kEndEffector, scene);
  ASSERT_EQ(r.frames[0].points_base.size(), 1u);
  EXPECT_NEAR(r.frames[5].points_base[0][0].x(), 0.5, 1e-12);
  EXPECT_NEAR(r.frames[5].points_base[0][1].y(), 0.03, 1e-12);
  EXPECT_NEAR(r.frames[5].points_base[0][3].z(), 0.25, 1e-12);
  EXPECT_EQ(r.frames[5].visible[0][2], 1);
}
