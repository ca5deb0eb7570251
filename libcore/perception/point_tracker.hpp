// The object-centric point tracker (paper Sec. III-B; TAPIP3D's role, done classically).
//
// 3D (default): per point, pyramidal Lucas-Kanade on colour with a forward-backward check, lifted
// to 3D with depth and intrinsics; per object, a rigid SE(3) motion fitted with a robust loss to
// the visible, consistent points (plus extra texture "support" points inside the mask, which
// make the motion estimate robust). Points that are occluded or fail the checks are predicted
// from their object's motion and flagged invisible; they are re-acquired when their predicted
// position is seen again (depth agrees) and Lucas-Kanade locks on.
// 2D (`--tracker 2d`, ablation): Lucas-Kanade on the query points only, depth read at the 2D
// location, no object model. EE (`--tracker ee`): end-effector points from the TCP pose.
//
// The tracker is online: start() on the first frame, then update() once per frame. Offline
// tracking is the same calls in a loop, so both give identical tracks.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "libcore/base/pose.hpp"
#include "libcore/geometry/camera.hpp"
#include "libcore/perception/rigid_fit.hpp"

namespace histpol::perception {

enum class TrackerKind { k3d, k2d, kEndEffector };
const char* tracker_name(TrackerKind kind);
TrackerKind parse_tracker(const std::string& name);  // "3d" | "2d" | "ee"

struct TrackerOptions {
  TrackerKind kind = TrackerKind::k3d;
  int support_points = 40;          // extra features per object for the motion fit (3D only)
  int lk_window_px = 9;
  int lk_levels = 4;
  double fb_max_px = 1.0;           // forward-backward consistency threshold
  double inlier_m = 0.015;          // a point farther than this from its object's motion is an outlier
  double visibility_depth_m = 0.02; // predicted vs observed depth agreement for "visible"
  int min_inliers = 4;              // below this the object keeps its last pose (occluded)
  int ransac_iterations = 60;       // 3-point motion hypotheses from Lucas-Kanade matches
  double max_step_m = 0.2;          // larger per-frame object motions are rejected as implausible
  double velocity_damping = 0.7;    // the motion prediction assumes the last motion slows down
  bool keyframe_anchoring = true;   // also match against the last keyframe (removes drift)
  int redetect_every = 3;           // search the whole frame for a lost object every N frames (0: never)
  int redetect_min_inliers = 8;
  double twin_redetect_radius_m = 0.08;  // an object with a look-alike is re-detected only this near its last pose
  bool gripper_hypothesis = true;   // predict held objects with the end effector's motion (TCP pose)
  bool depth_icp = true;            // refine each object's pose by point-to-plane ICP on the depth
  int surface_points = 120;         // dense first-frame surface samples per object for the depth fit
  int icp_iterations = 5;
  double departure_m = 0.005;       // depth this much beyond a pose shows the object has left it
  int depth_min_support = 10;       // a depth-only fit needs this many agreeing surface points ...
  double depth_min_fraction = 0.25; // ... and this share of its front-facing surface in view (occluders included)
  bool occluder_hypothesis = true;  // predict an object the hand covers and carries with the hand's motion
  bool carry_over_still_fit = true; // the hand's ICP-refined step beats a still fit that the depth explains worse
  bool support_prior = true;        // objects that started on the table rest on it unless carried (base -z is down)
  double max_fall_m = 0.2;          // ... when floating at most this far above their resting height
  double gripper_reach_m = 0.15;    // ... and farther than this from the TCP (it may hold them) ...
  int gripper_active_frames = 10;   // ... if the TCP moved in the last this many frames (a parked robot holds nothing)
  bool upright_prior = true;        // ... and stand upright on their base, as at the start (support_prior.cpp)
  bool settle_reseeds = true;       // ... and a settled object's points are re-seeded on its settled pose
  bool seat_on_base = true;         // an object that started on another (a lid on its box) sits on it again when near
  bool contact_motion = true;       // an object may move with a touching object that moved (box and lid)
  double contact_m = 0.03;          // surfaces closer than this touch (samples stop short of mask borders)
  bool depth_search = true;         // a lost object that left its pose is looked for nearby on the depth (lost_objects.cpp)
  double depth_search_m = 0.06;     // ... this far (per axis in the base xy plane)
  bool containment_volume = true;   // an object is contained only where it lies inside the container's volume (containment.cpp)
  bool color_redetect = true;       // a lost object of distinctive colour is looked for by its colour (color_model.hpp)
  RigidFitOptions fit;
  std::vector<Eigen::Vector3d> ee_points_tcp = {{0, 0, 0}, {0, 0.03, 0}, {0, -0.03, 0}, {0, 0, -0.05}, {0, 0, -0.1}};
};

struct TrackQuery {
  std::string name;
  cv::Mat mask;                       // CV_8U, object pixels non-zero (first frame)
  std::vector<cv::Point> query_px;    // the K reported points
};

struct TrackerFrame {
  const cv::Mat& color_bgr;
  const cv::Mat& depth;               // CV_16U
  Eigen::Matrix4d T_base_cam;
  Pose7 tcp;                          // for the EE variant
};

// One frame's output: [object][point].
struct FrameTracks {
  std::vector<std::vector<Eigen::Vector3d>> points_base;
  std::vector<std::vector<Eigen::Vector3d>> points_cam;
  std::vector<std::vector<uint8_t>> visible;
};

class OnlineTracker {
 public:
  OnlineTracker(const TrackerOptions& options, const geometry::PinholeCamera& camera, double depth_scale);
  ~OnlineTracker();
  OnlineTracker(OnlineTracker&&) noexcept;

  // Initialises from the first frame (EE ignores `objects` and tracks one "end_effector").
  FrameTracks start(const TrackerFrame& frame, const std::vector<TrackQuery>& objects);
  FrameTracks update(const TrackerFrame& frame);
  int frames_seen() const;
  std::vector<std::string> object_names() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace histpol::perception
