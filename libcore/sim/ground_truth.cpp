// Writing and reading the ground-truth files, and re-rendering recorded frames.
#include "libcore/sim/ground_truth.hpp"

#include <cmath>

#include <opencv2/imgcodecs.hpp>

#include "formats/npy/npy.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/sim/task.hpp"

namespace histpol::sim {
namespace fs = std::filesystem;

nlohmann::json spec_to_json(const ObjectSpec& s) {
  return {{"name", s.name},           {"kind", kind_name(s.kind)},       {"dims", s.dims},
          {"color_rgb", s.color_rgb}, {"texture_style", s.texture_style}, {"texture_seed", s.texture_seed}};
}

ObjectSpec spec_from_json(const nlohmann::json& j) {
  ObjectSpec s;
  s.name = j.at("name").get<std::string>();
  s.kind = kind_from_name(j.at("kind").get<std::string>());
  s.dims = j.at("dims").get<std::array<double, 4>>();
  s.color_rgb = j.at("color_rgb").get<uint32_t>();
  s.texture_style = j.at("texture_style").get<int>();
  s.texture_seed = j.at("texture_seed").get<uint32_t>();
  return s;
}

nlohmann::json camera_to_json(const CameraModel& c) {
  const Eigen::Matrix4d rm = c.T_base_cam.matrix().transpose();  // row-major in the file
  const std::vector<double> T(rm.data(), rm.data() + 16);
  return {{"serial", c.serial}, {"width", c.width}, {"height", c.height}, {"fx", c.fx}, {"fy", c.fy},
          {"cx", c.cx},         {"cy", c.cy},       {"T_base_cam", T}};
}

CameraModel camera_from_json(const nlohmann::json& j) {
  CameraModel c;
  c.serial = j.at("serial").get<std::string>();
  c.width = j.at("width").get<int>();
  c.height = j.at("height").get<int>();
  c.fx = j.at("fx").get<double>();
  c.fy = j.at("fy").get<double>();
  c.cx = j.at("cx").get<double>();
  c.cy = j.at("cy").get<double>();
  const auto T = j.at("T_base_cam").get<std::vector<double>>();
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int k = 0; k < 4; ++k) m(r, k) = T.at(static_cast<size_t>(r * 4 + k));
  c.T_base_cam.matrix() = m;
  return c;
}

namespace {

void append_pose7(std::vector<double>& out, const Pose& p) {
  const Pose7 v = to_pose7(p);
  out.insert(out.end(), v.data(), v.data() + 7);
}

Pose pose_at(const std::vector<double>& data, size_t offset) {
  Pose7 v;
  for (int k = 0; k < 7; ++k) v[k] = data[offset + k];
  return from_pose7(v);
}

void write_png(const fs::path& path, const cv::Mat& image) {
  std::vector<uint8_t> bytes;
  if (!cv::imencode(".png", image, bytes)) throw Error("cannot encode PNG", in_file(path.string()));
  write_file_atomic(path, bytes);
}

template <typename T>
void write_npy(const fs::path& path, const std::vector<int64_t>& shape, const std::vector<T>& values) {
  const std::span<const uint8_t> raw(reinterpret_cast<const uint8_t*>(values.data()), values.size() * sizeof(T));
  write_file_atomic(path, npy::encode(npy::dtype_of<T>(), shape, raw));
}

std::vector<std::pair<std::string, cv::Mat>> masks_from_ids(const cv::Mat& ids, const World& w) {
  std::vector<std::pair<std::string, cv::Mat>> masks;
  masks.reserve(static_cast<size_t>(w.num_objects()));
  for (int i = 0; i < w.num_objects(); ++i) masks.emplace_back(w.object(i).spec.name, ids == (i + 1));
  return masks;
}

}  // namespace

std::vector<std::pair<std::string, cv::Mat>> ground_truth_masks(SimEnv& env) {
  return masks_from_ids(env.exact_global().ids, env.world());
}

std::vector<std::pair<std::string, cv::Mat>> ground_truth_masks(const Observation& obs, const SimEnv& env) {
  if (obs.cameras.empty() || obs.cameras[0].exact.ids.empty())
    throw Error("observation has no global-camera render", ErrorContext{{}, obs.frame, "cameras", {}});
  return masks_from_ids(obs.cameras[0].exact.ids, env.world());
}

void GroundTruthRecorder::add_frame(const SimEnv& env, int64_t timestamp_ms) {
  const World& w = env.world();
  num_objects_ = w.num_objects();
  for (int i = 0; i < w.num_objects(); ++i) {
    append_pose7(poses_, w.pose(i));
    flags_.push_back(static_cast<uint8_t>((w.object(i).visible ? 1 : 0) | (w.object(i).show_extra ? 2 : 0)));
  }
  append_pose7(robot_, w.robot.tcp);
  robot_.push_back(w.robot.width_m);
  append_pose7(hand_, w.hand.pose);
  hand_.push_back(w.hand.visible ? 1.0 : 0.0);
  timestamps_.push_back(timestamp_ms);
  stages_.push_back(env.stage());
  preload_.push_back(env.in_preload());
}

void GroundTruthRecorder::write(const fs::path& dir, const SimEnv& env, const nlohmann::json& extra) const {
  fs::create_directories(dir / "masks");
  const World& w = env.world();
  const int64_t T = static_cast<int64_t>(timestamps_.size());
  nlohmann::json j = extra;
  j["format"] = "histpol-sim-ground-truth/1";
  j["task"] = env.options().task;
  j["camera"] = camera_to_json(env.global_camera());
  j["objects"] = nlohmann::json::array();
  for (int i = 0; i < w.num_objects(); ++i) {
    nlohmann::json o = spec_to_json(w.object(i).spec);
    o["id"] = i + 1;
    j["objects"].push_back(o);
  }
  j["task_objects"] = nlohmann::json::array();
  for (int i : env.relevant_objects()) j["task_objects"].push_back(w.object(i).spec.name);
  j["timestamps_ms"] = timestamps_;
  int robot_start = 0;
  while (robot_start < T && preload_[static_cast<size_t>(robot_start)]) ++robot_start;
  j["robot_start_frame"] = robot_start;
  j["stage_per_frame"] = stages_;
  j["decisions"] = nlohmann::json::array();
  for (const DecisionRecord& d : env.decisions())
    j["decisions"].push_back({{"decision", std::string("D").append(std::to_string(d.index))}, {"index", d.index}, {"choice", d.choice},
                              {"correct", d.correct}, {"frame", d.frame},
                              {"timestamp_ms", d.frame < T ? timestamps_[static_cast<size_t>(d.frame)] : timestamps_.back()}});
  j["num_decisions"] = env.num_decisions();
  j["stage"] = env.stage();
  j["success"] = env.success();
  write_file_atomic(dir / "scene.json", j.dump(1) + "\n");
  write_npy(dir / "object_poses.npy", {T, num_objects_, 7}, poses_);
  write_npy(dir / "object_flags.npy", {T, num_objects_}, flags_);
  write_npy(dir / "robot.npy", {T, 8}, robot_);
  write_npy(dir / "hand.npy", {T, 8}, hand_);
  if (!first_ids_.empty()) {
    write_png(dir / "first_frame_ids.png", first_ids_);
    for (const auto& [name, mask] : masks_from_ids(first_ids_, w)) write_png(dir / "masks" / (name + ".png"), mask);
  }
}

GroundTruthEpisode GroundTruthEpisode::load(const fs::path& dir) {
  GroundTruthEpisode g;
  g.dir_ = dir;
  const fs::path scene = dir / "scene.json";
  try {
    g.scene_ = nlohmann::json::parse(read_file(scene));
    g.camera_ = camera_from_json(g.scene_.at("camera"));
    for (const auto& o : g.scene_.at("objects")) g.specs_.push_back(spec_from_json(o));
    g.timestamps_ = g.scene_.at("timestamps_ms").get<std::vector<int64_t>>();
    g.robot_start_frame_ = g.scene_.at("robot_start_frame").get<int>();
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("malformed ground-truth scene: ") + e.what(), in_file(scene.string()));
  }
  for (const auto& s : g.specs_) g.visuals_.push_back(build_visual(s));
  const auto T = static_cast<int64_t>(g.timestamps_.size());
  const auto N = static_cast<int64_t>(g.specs_.size());
  auto load = [&](const char* name, std::vector<int64_t> shape) {
    npy::Array a = npy::read(dir / name);
    if (a.shape() != shape) throw Error("unexpected array shape", ErrorContext{(dir / name).string(), {}, name, {}});
    return a;
  };
  g.poses_ = load("object_poses.npy", {T, N, 7}).values<double>();
  g.flags_ = load("object_flags.npy", {T, N}).values<uint8_t>();
  g.robot_ = load("robot.npy", {T, 8}).values<double>();
  g.hand_ = load("hand.npy", {T, 8}).values<double>();
  return g;
}

int GroundTruthEpisode::find(const std::string& name) const {
  for (int i = 0; i < num_objects(); ++i)
    if (specs_[i].name == name) return i;
  return -1;
}

Pose GroundTruthEpisode::object_pose(int frame, int object) const {
  return pose_at(poses_, (static_cast<size_t>(frame) * num_objects() + object) * 7);
}

const RenderBuffers& GroundTruthEpisode::render(int frame) {
  if (frame < 0 || frame >= num_frames())
    throw Error("frame out of range", ErrorContext{dir_.string(), frame, {}, {}});
  if (cache_frame_ == frame) return cache_;
  std::vector<RenderItem> items;
  items.push_back({&static_scene_visual(), Pose::Identity(), 0, false});
  for (int i = 0; i < num_objects(); ++i) {
    const uint8_t f = flags_[static_cast<size_t>(frame) * num_objects() + i];
    if (f & 1) items.push_back({visuals_[i].get(), object_pose(frame, i), static_cast<uint8_t>(i + 1), (f & 2) != 0});
  }
  append_gripper_items(items, pose_at(robot_, static_cast<size_t>(frame) * 8), robot_[static_cast<size_t>(frame) * 8 + 7]);
  if (hand_[static_cast<size_t>(frame) * 8 + 7] > 0.5)
    items.push_back({&hand_visual(), pose_at(hand_, static_cast<size_t>(frame) * 8), kHandId, false});
  renderer_.render(camera_, items, cache_);
  cache_frame_ = frame;
  return cache_;
}

PointState GroundTruthEpisode::point_state(int frame, int object, const Vec3& p_local) {
  return sim::point_state(camera_, render(frame), static_cast<uint8_t>(object + 1), object_pose(frame, object), p_local);
}

std::optional<std::pair<int, Vec3>> GroundTruthEpisode::locate_pixel(int frame, int u, int v) {
  const RenderBuffers& b = render(frame);
  if (u < 0 || v < 0 || u >= camera_.width || v >= camera_.height) return std::nullopt;
  const int id = b.ids.at<uint8_t>(v, u);
  const float z = b.depth_m.at<float>(v, u);
  if (id == 0 || id > num_objects() || z <= 0) return std::nullopt;
  const Vec3 p_cam((u - camera_.cx) * z / camera_.fx, (v - camera_.cy) * z / camera_.fy, z);
  return std::make_pair(id - 1, Vec3(object_pose(frame, id - 1).inverse() * (camera_.T_base_cam * p_cam)));
}

std::vector<PointState> GroundTruthEpisode::track(int object, const Vec3& p_local) {
  std::vector<PointState> out;
  out.reserve(static_cast<size_t>(num_frames()));
  for (int f = 0; f < num_frames(); ++f) out.push_back(point_state(f, object, p_local));
  return out;
}

std::vector<Vec3> GroundTruthEpisode::sample_surface_points(int frame, int object, int count, uint64_t seed) {
  const RenderBuffers& b = render(frame);
  std::vector<cv::Point> pixels;
  cv::findNonZero(b.ids == (object + 1), pixels);
  Rng rng(seed);
  std::vector<Vec3> out;
  for (int k = 0; k < count && !pixels.empty(); ++k) {  // without replacement
    const size_t i = static_cast<size_t>(rng.below(static_cast<int>(pixels.size())));
    if (auto hit = locate_pixel(frame, pixels[i].x, pixels[i].y); hit && hit->first == object) out.push_back(hit->second);
    pixels[i] = pixels.back();
    pixels.pop_back();
  }
  return out;
}

std::vector<std::string> GroundTruthEpisode::task_objects() const {
  if (!scene_.contains("task_objects")) {
    std::vector<std::string> all;
    for (const auto& s : specs_) all.push_back(s.name);
    return all;
  }
  return scene_.at("task_objects").get<std::vector<std::string>>();
}

}  // namespace histpol::sim
