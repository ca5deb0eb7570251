// SimEnv: the simulator as the tracking, dataset and deploy stages drive it.
//   reset(seed) -> [step_preload() while in_preload()] -> step(action) ... until done()
//   observe() renders the cameras at the current state; stage() / decisions() / success()
//   report the task judge; point_state() / locate_pixel() give ground truth for trackers.
#pragma once

#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "libcore/sim/expert.hpp"
#include "libcore/sim/metrics.hpp"
#include "libcore/sim/renderer.hpp"
#include "libcore/sim/task.hpp"
#include "libcore/sim/trial_records.hpp"
#include "libcore/sim/world.hpp"

namespace histpol::sim {

// The robot is at rest while its TCP stays within these of where the rest began (and its gripper
// within kRestWidthM); idle_stop_s at rest ends the trial as the robot's own stop. Over the 5 s
// default, 2 cm is a mean speed of 4 mm/s, a hundredth of the arm's 0.4 m/s: it takes in a
// learned policy's chunk-to-chunk jitter (1.4-2 mm) and its slow creep at home (2-3 mm/s,
// docs/results.md), and nothing that reaches for an object.
constexpr double kRestRadiusM = 0.02, kRestAngleRad = 3.0 * M_PI / 180.0, kRestWidthM = 0.002;

struct SimOptions {
  std::string task = "add_salt";
  int width = 640, height = 480;       // both cameras
  bool wrist_camera = false;           // also render the in-hand camera (serial 043322070878)
  DepthNoiseOptions depth_noise;       // off by default
  double control_hz = 10.0;
  double max_episode_s = 150.0;        // the robot phase ends (as a stop) after this long
  double idle_stop_s = 5.0;            // ... or after this long at rest (0: never; see kRestRadiusM)
  double grasp_assist_m = 0;           // World::grasp_assist_m: a diagnostic, 0 in every benchmark
  double slip_probability = 0;         // World::slip_probability: missed grasps for demonstrations
  Eigen::Matrix4d T_icam_tcp = default_T_icam_tcp();  // wrist camera hand-eye constant
};

struct CameraImage {
  CameraModel camera;  // intrinsics and this frame's pose
  cv::Mat color_bgr;   // CV_8UC3
  cv::Mat depth_mm;    // CV_16UC1 (noise applied if enabled)
  RenderBuffers exact; // noiseless float depth and object ids
};

struct Observation {
  int frame = 0;            // 0 = first frame (a pre-loaded one for the guess tasks)
  bool preload = false;     // the human-hand phase, before the robot starts
  Pose7 tcp;                // xyz + wxyz, base frame
  double gripper_width_m = 0;
  std::vector<CameraImage> cameras;  // [0] global, [1] wrist if enabled
};

// Ground truth for one object surface point in one camera.
struct PointState {
  Vec3 p_base = Vec3::Zero();
  Vec3 p_cam = Vec3::Zero();
  double u = 0, v = 0;  // pixel coordinates (centres at integers)
  bool in_view = false;
  bool visible = false;  // in view, not occluded, not behind the camera
};

// The true position and visibility of `p_local` on the object with render id `id` at pose
// `T_base_obj`, given that frame's exact render from `cam`.
PointState point_state(const CameraModel& cam, const RenderBuffers& exact, uint8_t id,
                       const Pose& T_base_obj, const Vec3& p_local, double tolerance_m = 0.004);

class SimEnv {
 public:
  explicit SimEnv(SimOptions options);

  void reset(uint64_t seed);
  bool in_preload() const { return preload_index_ < static_cast<int>(preload_.size()); }
  int preload_frames() const { return static_cast<int>(preload_.size()); }
  void step_preload();               // advances the hand script one frame
  void step(const Action& action);   // one robot control period
  Observation observe();             // renders all cameras
  bool done() const { return done_; }

  int frame() const { return frame_; }
  int stage() const { return task_->stage(); }
  int num_decisions() const { return task_->num_decisions(); }
  std::vector<int> relevant_objects() const { return task_->relevant_objects(world_); }
  const std::vector<DecisionRecord>& decisions() const { return task_->decisions(); }
  bool success() const { return task_->success(world_); }
  TrialResult result() const;  // with the grasp attempts of closings that have ended
  const std::vector<Event>& last_events() const { return last_events_; }

  const World& world() const { return world_; }
  // For scripted interventions and tests (moving an object by hand, changing hidden state).
  World& mutable_world() { return world_; }
  Task& task() { return *task_; }
  const SimOptions& options() const { return opts_; }
  const CameraModel& global_camera() const { return global_; }
  CameraModel wrist_camera_now() const;

  // Ground truth at the current frame in the global camera (renders if needed).
  PointState point_state(int object, const Vec3& p_local);
  // The object (index) and object-frame point seen at pixel (u, v), if any.
  std::optional<std::pair<int, Vec3>> locate_pixel(int u, int v);
  // The exact render (colour, float depth, ids) of the current frame in the global camera,
  // without noise; rendered at most once per frame. Valid until the next observe() or step.
  const RenderBuffers& exact_global();

  // An expert for this episode (seeded from the episode seed, at this environment's rate).
  Expert make_expert(ExpertOptions options = {}) {
    options.control_hz = opts_.control_hz;
    return Expert(*task_, seed_, options);
  }

 private:
  void dispatch(const std::vector<Event>& events);
  void finish(int frame, bool timed_out);
  // Grasp-attempt bookkeeping after a robot step that started with this gap and held object.
  void observe_closing(double width_before, int held_before, int frame);
  void end_closing();
  void record_objects_at_start();  // on the robot's first step
  // Pours and dumps among the last step's events, measured against the nearest container.
  void record_pours();
  // Frame buffers reused across observe() calls unless a caller still holds them.
  struct Slot {
    RenderBuffers exact;
    cv::Mat depth_mm;
  };
  Slot& slot(size_t camera);

  SimOptions opts_;
  CameraModel global_;
  World world_;
  std::unique_ptr<Task> task_;
  Renderer renderer_;
  std::vector<RenderItem> items_;
  std::vector<HandCommand> preload_;
  int preload_index_ = 0;
  int frame_ = 0, robot_steps_ = 0, idle_steps_ = 0;
  Pose rest_anchor_;               // where the current rest began
  double rest_anchor_width_ = 0;
  bool done_ = false, timed_out_ = false;
  uint64_t seed_ = 0;
  std::vector<Event> last_events_;
  std::vector<GraspAttempt> grasp_attempts_;
  std::vector<PourRecord> pours_;
  std::vector<PlacementRecord> placements_;
  DipTracker dips_;
  std::vector<ObjectPlacement> objects_at_start_;
  std::optional<GraspAttempt> closing_;  // the closing in progress
  double closing_nearest_m_ = 0, closing_min_width_m_ = 0, closing_start_width_m_ = 0;
  std::vector<Slot> slots_;
  int cache_frame_ = -1;  // frame whose global render is in slots_[0]
};

}  // namespace histpol::sim
