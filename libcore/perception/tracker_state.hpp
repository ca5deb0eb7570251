// The 3D tracker's internal state, shared by the files that implement its steps (not a public
// header): point_tracker.cpp (the per-frame loop, Lucas-Kanade, the motion fit, keyframes),
// hand_carry.cpp (objects the human hand carries), object_contacts.cpp (touching objects move
// together), containment.cpp (an object hidden inside another rides with it), support_prior.cpp
// (objects rest on the table), lost_objects.cpp (re-detection of lost objects).
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "libcore/perception/color_model.hpp"
#include "libcore/perception/depth_fit.hpp"
#include "libcore/perception/occluder_motion.hpp"
#include "libcore/perception/point_tracker.hpp"
#include "libcore/perception/redetection.hpp"

namespace histpol::perception::detail {

// The space an object occupies, in frame-0 base coordinates, as containment needs it: the extents
// of its first-frame surface along the camera's horizontal viewing direction (u) and across it
// (v), and in height (base z). The camera sees only the object's front, so its unseen back is
// taken to reach as far behind as the object is wide (a box's front wall alone is a few
// millimetres deep).
struct ObjectVolume {
  Eigen::Vector2d u_dir = Eigen::Vector2d::UnitX();  // horizontal, away from the camera
  double u_min = 0, u_max = 0, v_min = 0, v_max = 0, z_min = 0, z_max = 0;
};
ObjectVolume object_volume(const SurfaceModel& surface, const Eigen::Vector3d& camera_base);

// How a container holds an object hidden behind it (containment.cpp).
enum class Hold { kNone, kBeneath, kInside };

struct ObjectState {
  std::string name;
  std::vector<Eigen::Vector3d> model;  // base-frame positions at frame 0; [0, K) are the queries
  std::vector<cv::Point2f> px;         // current image positions
  std::vector<uint8_t> locked;         // LK currently follows the point
  int num_queries = 0;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();       // frame-0 base -> current base
  Eigen::Matrix4d velocity = Eigen::Matrix4d::Identity();  // last frame-to-frame motion
  std::vector<Eigen::Vector3d> last_2d_points;           // 2D variant: last lifted positions
  int lost_frames = 0;                                   // frames since the motion was last fitted
  // Keyframe anchoring: points are also matched against the object's last keyframe, which
  // removes the drift of chaining frame-to-frame matches.
  std::shared_ptr<const std::vector<cv::Mat>> key_pyramid;
  std::vector<cv::Point2f> key_px;
  std::vector<uint8_t> key_valid;
  ObjectAppearance appearance;  // for re-detection
  ColorModel color;             // for re-detection by colour (only if the colour is distinctive)
  bool has_twin = false;        // another object looks the same (identical boxes)
  SurfaceModel surface;  // dense first-frame surface for depth scoring and ICP
  // Held by the gripper: it moved with the end effector in the last frames, so it keeps moving
  // with it while the gripper hides it.
  int attach_votes = 0;
  bool attached = false;
  // Covered by something (the human hand) in the last frame: where, to follow it if it carries
  // the object away.
  OccluderSample occluder;
  bool hand_carried = false;  // moved with its occluder and not released since
  bool hand_step = false;     // this frame's prediction is the occluder's motion
  bool hand_carried_before = false;  // hand_carried at the start of this frame
  int since_release = 1000;          // frames since the hand let go of it (and it was lost)
  ObjectVolume volume;               // for containment
  int container = -1;                // the object it is hidden inside (follow_occluding_object)
  int contained_frames = 0;
  Hold container_hold = Hold::kNone;  // inside the container, or beneath it (a box under its lid)
  Eigen::Matrix4d in_container = Eigen::Matrix4d::Identity();  // its pose in the container's frame
  Eigen::Matrix4d container_anchor = Eigen::Matrix4d::Identity();  // the container's pose when it first covered it
  bool contact_step = false;  // moved with a touching object this frame
  // Support: an object that started on the table and is not carried rests on it (gravity along
  // the base frame's -z), which fixes what neither Lucas-Kanade nor the depth sees.
  // (`prev_tcp` is this frame's TCP once update() has read it.)
  double rest_z = 0;          // lowest first-frame surface point (base z)
  bool on_table = false;
  int still_frames = 0;       // frames in a row whose steps left its pose where it was
  int base = -1;              // the object it rested on at the start (a lid's box), if any
};

inline double depth_at(const cv::Mat& depth, double u, double v, double scale) { return median_depth_m(depth, u, v, scale); }

// The lowest point (base z) of the object's surface at pose T.
inline double lowest_z(const ObjectState& o, const Eigen::Matrix4d& T) {
  double z = 1e9;
  for (const Eigen::Vector3d& m : o.surface.points) z = std::min(z, T.block<1, 3>(2, 0).dot(m) + T(2, 3));
  return z;
}

// Scales a rigid motion towards the identity (translation and rotation angle by `factor`).
Eigen::Matrix4d damped(const Eigen::Matrix4d& T, double factor);

}  // namespace histpol::perception::detail

namespace histpol::perception {

struct OnlineTracker::State {
  using ObjectState = detail::ObjectState;
  using Hold = detail::Hold;
  TrackerOptions opt;
  geometry::PinholeCamera cam;
  double depth_scale;
  std::vector<ObjectState> objects;
  std::vector<cv::Mat> prev_pyramid;
  int frames = 0;
  Eigen::Matrix4d prev_tcp = Eigen::Matrix4d::Identity();
  bool prev_tcp_valid = false;
  Eigen::Matrix4d tcp_motion = Eigen::Matrix4d::Identity();  // this frame's end-effector motion
  bool tcp_moved = false;
  int since_tcp_moved = 1000;  // frames since the end effector last moved

  const DepthView* view = nullptr;  // the current frame's depth, during update()

  // How well a pose explains the depth image: surface points that agree with the measured depth
  // minus those where the camera sees through the predicted surface.
  int depth_support(const ObjectState& o, const Eigen::Matrix4d& T) const {
    const DepthScore d = score_pose(o.surface, T, *view, opt.inlier_m);
    return d.support - d.through;
  }

  Eigen::Vector3d lift(const cv::Point2f& p, double z, const Eigen::Matrix4d& T_base_cam) const {
    return geometry::transform_point(T_base_cam, cam.backproject(p.x, p.y, z));
  }

  std::vector<cv::Mat> pyramid(const cv::Mat& color) const;
  DepthAlignOptions icp_options() const {
    DepthAlignOptions a;
    a.iterations = opt.icp_iterations;
    return a;
  }
  // The depth shows the object gone from its last pose (the camera sees through it there), so a
  // depth-only fit elsewhere is not a slide along an ambiguous surface.
  bool departed(const ObjectState& o) const {
    const DepthScore d = score_pose(o.surface, o.T, *view, opt.departure_m);
    return d.through >= std::max(3, d.in_view / 10);
  }
  // The prediction moves the object noticeably (more than the noise of holding still).
  static bool moving_prediction(const Eigen::Matrix4d& T_hold, const Eigen::Matrix4d& T_pred) {
    const Eigen::Matrix4d D = T_pred * rigid_inverse(T_hold);
    return D.topRightCorner<3, 1>().norm() > 0.003 || Eigen::AngleAxisd(Eigen::Matrix3d(D.topLeftCorner<3, 3>())).angle() > 0.03;
  }

  OccluderOptions occluder_options() const {
    OccluderOptions o;
    o.nearer_m = opt.visibility_depth_m;
    return o;
  }

  // point_tracker.cpp
  FrameTracks output(const TrackerFrame& f);
  void track_lk(const std::vector<cv::Mat>& cur, std::vector<cv::Point2f>& from, std::vector<cv::Point2f>& to,
                std::vector<uint8_t>& ok) const;
  void update_3d(ObjectState& o, const std::vector<cv::Point2f>& tracked, const std::vector<uint8_t>& ok,
                 const std::vector<uint8_t>& followed, const TrackerFrame& f, const Eigen::Matrix4d& T_pred,
                 uint64_t seed, double hidden_fraction);
  void update_attachment(ObjectState& o, const Eigen::Matrix4d& T_new, bool fitted) const;
  void anchor_to_keyframe(ObjectState& o, const std::vector<cv::Mat>& cur, const TrackerFrame& f);
  void place(ObjectState& o, const Eigen::Matrix4d& T, const Eigen::Matrix4d& velocity, const TrackerFrame& f);
  // hand_carry.cpp
  std::vector<std::optional<Eigen::Vector3d>> occluder_motions(const std::vector<cv::Mat>& cur) const;
  void predict_with_occluder(ObjectState& o, const std::optional<Eigen::Vector3d>& hand, Eigen::Matrix4d& predicted);
  // object_contacts.cpp
  void follow_contacts(const std::vector<Eigen::Matrix4d>& T_before, const TrackerFrame& f);
  // containment.cpp
  void follow_occluding_object(ObjectState& o, const std::vector<Eigen::Matrix4d>& T_before, const TrackerFrame& f);
  struct Cover {
    int in_view = 0, seen = 0, through = 0, covered = 0;
    std::vector<Eigen::Vector3d> X_base;  // a sample of the covering points (base frame)
  };
  Cover cover_of(const ObjectState& o, const TrackerFrame& f);
  Hold hold_of(const ObjectState& o, const ObjectState& container, const Eigen::Matrix4d& T_container) const;
  bool seen_on_container(const ObjectState& o, const std::vector<Eigen::Vector3d>& observed) const;
  // Lost inside a container that held still around it for a few frames.
  static bool contained(const ObjectState& o) { return o.lost_frames > 0 && o.container >= 0 && o.contained_frames >= 3; }
  // support_prior.cpp
  void settle(ObjectState& o, const TrackerFrame& f);
  void seat(ObjectState& o, const TrackerFrame& f);
  // lost_objects.cpp
  void redetect(ObjectState& o, const cv::Mat& gray, const TrackerFrame& f, uint64_t seed);
  bool redetect_by_color(ObjectState& o, const TrackerFrame& f);
  bool search_by_depth(ObjectState& o, const TrackerFrame& f);
  std::pair<int, int> color_support(const ObjectState& o, const Eigen::Matrix4d& T, const TrackerFrame& f);  // (depth-confirmed, of those coloured)
  void update_color_scene(const TrackerFrame& f);
  const cv::Mat& color_frame(const TrackerFrame& f);  // this frame's colour grid, computed once
  ColorModelOptions color_options;
  cv::Mat color_grid_cache;
  int color_grid_frame = -1;
  cv::Mat explained_pixels(const ObjectState& self, const TrackerFrame& f) const;
  Redetector redetector;
};

}  // namespace histpol::perception
