// SimEnv: episode bookkeeping around World + Task, rendering, and ground-truth queries.
#include "libcore/sim/env.hpp"

#include <cmath>
#include <limits>

#include "libcore/sim/motion.hpp"

namespace histpol::sim {

PointState point_state(const CameraModel& cam, const RenderBuffers& exact, uint8_t id,
                       const Pose& T_base_obj, const Vec3& p_local, double tolerance_m) {
  PointState s;
  s.p_base = T_base_obj * p_local;
  s.p_cam = cam.T_base_cam.inverse() * s.p_base;
  if (s.p_cam.z() <= cam.near_m) return s;
  s.u = cam.fx * s.p_cam.x() / s.p_cam.z() + cam.cx;
  s.v = cam.fy * s.p_cam.y() / s.p_cam.z() + cam.cy;
  const int iu = static_cast<int>(std::lround(s.u)), iv = static_cast<int>(std::lround(s.v));
  s.in_view = iu >= 0 && iv >= 0 && iu < cam.width && iv < cam.height;
  if (!s.in_view) return s;
  // Visible if some pixel around the projection shows this object at this depth (the point may
  // sit exactly on a silhouette, where the nearest pixel centre belongs to a neighbour).
  for (int dy = -1; dy <= 1 && !s.visible; ++dy) {
    for (int dx = -1; dx <= 1 && !s.visible; ++dx) {
      const int x = iu + dx, y = iv + dy;
      if (x < 0 || y < 0 || x >= cam.width || y >= cam.height) continue;
      if (exact.ids.at<uint8_t>(y, x) != id) continue;
      if (std::abs(exact.depth_m.at<float>(y, x) - s.p_cam.z()) < tolerance_m) s.visible = true;
    }
  }
  return s;
}

SimEnv::SimEnv(SimOptions options) : opts_(std::move(options)) {
  global_ = default_global_camera(opts_.width, opts_.height);
  task_ = make_task(opts_.task);  // validates the name early
}

void SimEnv::reset(uint64_t seed) {
  seed_ = seed;
  world_ = World();
  world_.grasp_assist_m = opts_.grasp_assist_m;
  world_.slip_probability = opts_.slip_probability;
  world_.slip_rng = Rng(seed ^ 0x511B5EEDULL);  // its own stream: the layout's draws stay as they were
  task_ = make_task(opts_.task);
  Rng rng(seed);
  task_->setup(world_, rng);
  preload_ = task_->preload_script(world_, rng, opts_.control_hz);
  preload_index_ = 0;
  frame_ = robot_steps_ = idle_steps_ = 0;
  rest_anchor_ = world_.robot.tcp;
  rest_anchor_width_ = world_.robot.width_m;
  done_ = timed_out_ = false;
  last_events_.clear();
  grasp_attempts_.clear();
  pours_.clear();
  placements_.clear();
  dips_.reset();
  objects_at_start_.clear();
  closing_.reset();
  cache_frame_ = -1;
}

void SimEnv::step_preload() {
  if (!in_preload()) return;
  const double dt = 1.0 / opts_.control_hz;
  Action hold;
  hold.tcp = world_.robot.tcp;
  hold.gripper_width_m = world_.robot.width_m;
  // Hand events are not judged: the pre-loaded phase is memory, not robot behaviour.
  last_events_ = world_.step(hold, &preload_[preload_index_++], dt, frame_);
  ++frame_;
}

void SimEnv::step(const Action& action) {
  if (done_) return;
  if (in_preload()) {
    step_preload();
    return;
  }
  if (robot_steps_ == 0) record_objects_at_start();
  const double dt = 1.0 / opts_.control_hz;
  const double width_before = world_.robot.width_m;
  const int held_before = world_.robot.held;
  const HandCommand hidden{world_.hand.pose, false, -1, false};
  last_events_ = world_.step(action, &hidden, dt, frame_);
  dispatch(last_events_);
  observe_closing(width_before, held_before, frame_);
  record_pours();
  for (const Event& e : last_events_)
    if (auto placement = placement_of(world_, e)) placements_.push_back(*placement);
  dips_.observe(world_, last_events_, frame_);
  ++robot_steps_;
  // At rest = still inside a small neighbourhood of where the rest began (kRestRadiusM). Measured
  // against that anchor rather than step to step, so a policy that jitters in place (each new
  // action chunk starting a millimetre or two from where the last one led) comes to rest, while
  // one that reaches for something (faster than 4 mm/s on average) soon leaves it.
  const bool left_rest = (world_.robot.tcp.translation() - rest_anchor_.translation()).norm() > kRestRadiusM ||
                         rotation_angle(world_.robot.tcp, rest_anchor_) > kRestAngleRad ||
                         std::abs(world_.robot.width_m - rest_anchor_width_) > kRestWidthM;
  if (left_rest) {
    rest_anchor_ = world_.robot.tcp;
    rest_anchor_width_ = world_.robot.width_m;
    idle_steps_ = 0;
  } else {
    ++idle_steps_;
  }
  const int frame = frame_;
  ++frame_;
  const double hz = opts_.control_hz;
  if (action.stop || (opts_.idle_stop_s > 0 && idle_steps_ >= opts_.idle_stop_s * hz))
    finish(frame, false);
  else if (robot_steps_ >= opts_.max_episode_s * hz)
    finish(frame, true);
}

void SimEnv::dispatch(const std::vector<Event>& events) {
  for (const Event& e : events)
    if (!e.by_hand) task_->on_event(e, world_);
}

void SimEnv::observe_closing(double width_before, int held_before, int frame) {
  int grasped = -1;
  for (const Event& e : last_events_)
    if (e.type == EventType::Grasp && !e.by_hand) grasped = e.object;
  const bool closing = held_before < 0 && (grasped >= 0 || world_.robot.width_m < width_before - 1e-6);
  if (!closing) {
    end_closing();
    return;
  }
  if (!closing_) {
    closing_ = GraspAttempt{};
    closing_->frame = frame;
    closing_nearest_m_ = std::numeric_limits<double>::infinity();
    closing_start_width_m_ = width_before;
  }
  closing_min_width_m_ = world_.robot.width_m;
  auto measure = [&](int i) {
    const ObjectState& o = world_.object(i);
    closing_->object = i;
    closing_->object_name = o.spec.name;
    closing_->offset_tcp_m = world_.grasp_point_in_tcp(i);
    closing_->offset_base_m = world_.robot.tcp.linear() * closing_->offset_tcp_m;
    closing_->yaw_error_deg = o.shape.grasp_any_yaw ? 0.0 : finger_yaw_error_deg(world_.robot.tcp, world_.pose(i));
    closing_->along_handle_m = world_.grasp_along_handle(i);
  };
  if (grasped >= 0) {
    measure(grasped);
    closing_->grasped = true;
    if (world_.assisted_grasp_offset_tcp_m) {  // where the fingers met it, not where the assist centred it
      closing_->assisted = true;
      closing_->offset_tcp_m = *world_.assisted_grasp_offset_tcp_m;
      closing_->offset_base_m = world_.robot.tcp.linear() * closing_->offset_tcp_m;
    }
    end_closing();
    return;
  }
  for (int i = 0; i < world_.num_objects(); ++i) {
    const ObjectState& o = world_.object(i);
    if (!o.shape.graspable || !o.visible || world_.held_by_gripper(i)) continue;
    const double d = world_.grasp_point_in_tcp(i).norm();
    if (d < closing_nearest_m_) {
      closing_nearest_m_ = d;
      measure(i);
    }
  }
}

void SimEnv::record_objects_at_start() {
  objects_at_start_.clear();
  for (int i = 0; i < world_.num_objects(); ++i)
    objects_at_start_.push_back({world_.object(i).spec.name, world_.pose(i).translation()});
}

void SimEnv::end_closing() {
  // An attempt is a closing that could have taken its object: one that never narrowed past the
  // object's width was pre-shaping the hand, and one that began already inside it (a gripper left
  // half shut after a miss, drifting) closed on nothing; it could not have grasped (World::step).
  if (closing_) {
    const auto could_take = [&](int i) {
      const double width = world_.object(i).shape.grasp_width;
      return closing_min_width_m_ < width && closing_start_width_m_ >= width - kGraspWidthToleranceM;
    };
    if (closing_->grasped || (closing_->object >= 0 && could_take(closing_->object))) grasp_attempts_.push_back(*closing_);
  }
  closing_.reset();
}

void SimEnv::record_pours() {
  for (const Event& e : last_events_) {
    if (e.by_hand || (e.type != EventType::Pour && e.type != EventType::Dump && e.type != EventType::Spill)) continue;
    PourRecord p;
    p.frame = e.frame;
    p.tool = world_.object(e.object).spec.name;
    p.caught = e.other >= 0;
    const int c = p.caught ? e.other : world_.nearest_container(e.at, e.object);
    if (c >= 0) {
      const ObjectState& o = world_.object(c);
      p.container = o.spec.name;
      p.offset_m = e.at - world_.pose(c) * Vec3(0, 0, o.shape.height);
      p.opening_radius_m = o.shape.inner_half;
    }
    pours_.push_back(p);
  }
}

void SimEnv::finish(int frame, bool timed_out) {
  end_closing();
  dips_.finish();
  Event stop;
  stop.type = EventType::Stop;
  stop.frame = frame;
  last_events_.push_back(stop);
  // A robot stopped by the clock while still acting (re-trying a grasp, say) did not choose to
  // stop: the decision it was working towards is left unreached, an execution failure, rather
  // than judged as "remain idle" (docs/metrics.md).
  if (!timed_out) task_->on_event(stop, world_);
  timed_out_ = timed_out;
  done_ = true;
}

TrialResult SimEnv::result() const {
  return {task_->num_decisions(), task_->decisions(), task_->success(world_), grasp_attempts_, pours_,
          placements_, dips_.dips(), timed_out_, objects_at_start_};
}

CameraModel SimEnv::wrist_camera_now() const {
  CameraModel cam = default_wrist_camera(opts_.width, opts_.height);
  Pose T_icam_tcp;
  T_icam_tcp.matrix() = opts_.T_icam_tcp;
  cam.T_base_cam = world_.robot.tcp * T_icam_tcp.inverse();
  return cam;
}

SimEnv::Slot& SimEnv::slot(size_t camera) {
  if (slots_.size() <= camera) slots_.resize(camera + 1);
  Slot& s = slots_[camera];
  const auto held = [](const cv::Mat& m) { return m.u != nullptr && m.u->refcount > 1; };
  if (held(s.exact.color_bgr) || held(s.exact.depth_m) || held(s.exact.ids) || held(s.depth_mm)) {
    s = Slot{};  // the caller keeps the old images; render into fresh ones
    if (camera == 0) cache_frame_ = -1;
  }
  return s;
}

Observation SimEnv::observe() {
  Observation obs;
  obs.frame = frame_;
  obs.preload = in_preload();
  obs.tcp = to_pose7(world_.robot.tcp);
  obs.gripper_width_m = world_.robot.width_m;
  world_.render_items(items_);
  std::vector<CameraModel> cams = {global_};
  if (opts_.wrist_camera) cams.push_back(wrist_camera_now());
  for (size_t c = 0; c < cams.size(); ++c) {
    Slot& s = slot(c);
    renderer_.render(cams[c], items_, s.exact);
    depth_to_mm(s.exact.depth_m, s.depth_mm);
    apply_depth_noise(s.depth_mm, s.exact.color_bgr, opts_.depth_noise,
                      seed_ * 1000003ULL + static_cast<uint64_t>(frame_) * 7 + c);
    if (c == 0) cache_frame_ = frame_;
    CameraImage img;
    img.camera = cams[c];
    img.exact = s.exact;
    img.color_bgr = s.exact.color_bgr;
    img.depth_mm = s.depth_mm;
    obs.cameras.push_back(std::move(img));
  }
  return obs;
}

const RenderBuffers& SimEnv::exact_global() {
  if (cache_frame_ != frame_) {
    Slot& s = slot(0);
    world_.render_items(items_);
    renderer_.render(global_, items_, s.exact);
    depth_to_mm(s.exact.depth_m, s.depth_mm);
    cache_frame_ = frame_;
  }
  return slots_[0].exact;
}

PointState SimEnv::point_state(int object, const Vec3& p_local) {
  return sim::point_state(global_, exact_global(), static_cast<uint8_t>(object + 1), world_.pose(object), p_local);
}

std::optional<std::pair<int, Vec3>> SimEnv::locate_pixel(int u, int v) {
  const RenderBuffers& b = exact_global();
  if (u < 0 || v < 0 || u >= global_.width || v >= global_.height) return std::nullopt;
  const int id = b.ids.at<uint8_t>(v, u);
  const float z = b.depth_m.at<float>(v, u);
  if (id == 0 || id > world_.num_objects() || z <= 0) return std::nullopt;
  const Vec3 p_cam((u - global_.cx) * z / global_.fx, (v - global_.cy) * z / global_.fy, z);
  const Vec3 p_base = global_.T_base_cam * p_cam;
  return std::make_pair(id - 1, Vec3(world_.pose(id - 1).inverse() * p_base));
}

}  // namespace histpol::sim
