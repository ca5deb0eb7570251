// Reader for the RH20T release layout: cam_<serial>/{color,depth}.mp4 with pickled
// timestamps.npy, and transformed/{tcp,tcp_base,gripper,joint}.npy pickled dicts
// (rh20t_api conventions: ms timestamps, TCP xyz + quaternion wxyz, gripper width element 0 in mm).
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/videoio.hpp>

#include "formats/ingest/episode_plan.hpp"
#include "formats/ingest/sync.hpp"
#include "formats/pickle/pickle.hpp"
#include "formats/rise/rise_layout.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"

namespace histpol::ingest {
namespace fs = std::filesystem;
using pickle::Value;

namespace {

bool is_rh20t_scene(const fs::path& dir) {
  if (!fs::exists(dir / "metadata.json")) return false;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && e.path().filename().string().rfind("cam_", 0) == 0 && fs::exists(e.path() / "color.mp4")) return true;
  return false;
}

Value::Ptr load_dict(const fs::path& path, const std::string& what) {
  if (!fs::exists(path))
    throw Error("missing " + what, ErrorContext{path.string(), {}, {}, "download the scene's transformed/ data (and RH20T_depth for depth.mp4)"});
  Value::Ptr v = pickle::load_npy(path);
  if (v->type != Value::Type::kDict) throw Error(what + " must hold a dict keyed by camera serial", in_file(path.string()));
  return v;
}

const Value& entry_for(const Value& dict, const std::string& serial, const fs::path& file) {
  if (const Value* v = dict.find(serial)) return *v;
  throw Error("no entry for camera " + serial, ErrorContext{file.string(), {}, serial, "pick cameras present in transformed/ with --camera"});
}

struct PoseSamples {
  std::vector<int64_t> timestamps;
  std::vector<Pose7> poses;
};

PoseSamples read_pose_list(const Value& list, const fs::path& file, const std::string& serial) {
  if (list.type != Value::Type::kList) throw Error("expected a list of {timestamp, tcp} dicts", ErrorContext{file.string(), {}, serial, {}});
  PoseSamples s;
  for (const auto& item : list.items) {
    const int64_t t = item->at("timestamp", file.string()).as_int(file.string());
    const auto v = item->at("tcp", file.string()).as_doubles(file.string());
    if (v.size() < 7) throw Error("tcp entry needs xyz + quaternion", ErrorContext{file.string(), t, "tcp", {}});
    Pose7 p;
    for (int i = 0; i < 7; ++i) p[i] = v[static_cast<size_t>(i)];
    if (!p.allFinite()) throw Error("TCP pose holds NaN or Inf", ErrorContext{file.string(), t, "tcp", "re-download or drop this scene"});
    if (std::abs(quaternion_norm(p) - 1) > kUnitQuaternionTolerance)
      throw Error("TCP quaternion is not unit (norm " + std::to_string(quaternion_norm(p)) + ")",
                  ErrorContext{file.string(), t, "tcp", "RH20T stores x, y, z, qw, qx, qy, qz"});
    s.timestamps.push_back(t);
    s.poses.push_back(p);
  }
  require_increasing(s.timestamps, file.string(), "timestamp");
  return s;
}

// {ts: value} dicts (gripper, joints), sorted by time.
std::vector<std::pair<int64_t, const Value*>> timed_entries(const Value& dict, const fs::path& file) {
  std::vector<std::pair<int64_t, const Value*>> out;
  if (dict.type != Value::Type::kDict) throw Error("expected a {timestamp: value} dict", in_file(file.string()));
  for (const auto& [k, v] : dict.entries) out.emplace_back(k->as_int(file.string()), v.get());
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  return out;
}

std::vector<int64_t> int_list(const Value& v, const fs::path& file, const std::string& field) {
  std::vector<int64_t> out;
  if (v.type == Value::Type::kArray) {
    for (double d : v.as_doubles(file.string())) out.push_back(static_cast<int64_t>(std::llround(d)));
    return out;
  }
  if (v.type != Value::Type::kList && v.type != Value::Type::kTuple)
    throw Error("expected a list of timestamps", ErrorContext{file.string(), {}, field, {}});
  for (const auto& item : v.items) out.push_back(item->as_int(file.string()));
  return out;
}

}  // namespace

std::vector<SourceEpisode> discover_rh20t(const fs::path& root) { return discover_episodes(root, is_rh20t_scene); }

EpisodePlan plan_rh20t(const SourceEpisode& source, const IngestOptions& options) {
  EpisodePlan plan;
  plan.name = source.name;
  plan.source = source.dir;
  const fs::path& dir = source.dir;
  const fs::path meta_path = dir / "metadata.json";
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(read_file(meta_path));
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("invalid metadata.json: ") + e.what(), in_file(meta_path.string()));
  }
  const int64_t calib_ts = meta.value("calib", int64_t{-1});
  const fs::path calib_dir = find_calib_root(dir) / std::to_string(calib_ts);
  if (calib_ts < 0 || !fs::is_directory(calib_dir))
    throw Error("missing calibration " + std::to_string(calib_ts), ErrorContext{calib_dir.string(), {}, "calib",
                                                                               "download RH20T_cfg*/calib, or point metadata.calib at an existing calib folder"});
  const rise::Calibration calib = rise::read_calibration(calib_dir);
  const int64_t finish_time = meta.value("finish_time", INT64_MAX);

  std::vector<std::string> serials;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (!e.is_directory() || name.rfind("cam_", 0) != 0 || !fs::exists(e.path() / "color.mp4")) continue;
    const std::string serial = name.substr(4);
    if (!options.cameras.empty() && std::find(options.cameras.begin(), options.cameras.end(), serial) == options.cameras.end()) continue;
    serials.push_back(serial);
  }
  std::sort(serials.begin(), serials.end());
  if (serials.empty()) throw Error("scene has no selected camera with color.mp4", in_file(dir.string()));

  const fs::path tf = dir / "transformed";
  const Value::Ptr tcp_base = load_dict(tf / "tcp_base.npy", "transformed/tcp_base.npy");
  const Value::Ptr tcp_cam = load_dict(tf / "tcp.npy", "transformed/tcp.npy");
  const Value::Ptr gripper = load_dict(tf / "gripper.npy", "transformed/gripper.npy");
  const Value::Ptr joint = fs::exists(tf / "joint.npy") ? load_dict(tf / "joint.npy", "transformed/joint.npy") : nullptr;

  struct CameraStreams {
    std::vector<int64_t> color, depth;
  };
  std::vector<CameraStreams> cam_streams;
  for (const auto& serial : serials) {
    CameraPlan cam;
    const fs::path cam_dir = dir / ("cam_" + serial);
    cam.info.serial = serial;
    cam.color_video = cam_dir / "color.mp4";
    cam.depth_video = cam_dir / "depth.mp4";
    if (!fs::exists(cam.depth_video))
      throw Error("missing depth.mp4", ErrorContext{cam.depth_video.string(), {}, "depth", "copy it from the RH20T_depth download"});
    const Value::Ptr ts = load_dict(cam_dir / "timestamps.npy", "cam_" + serial + "/timestamps.npy");
    CameraStreams s{int_list(ts->at("color", (cam_dir / "timestamps.npy").string()), cam_dir / "timestamps.npy", "color"),
                    int_list(ts->at("depth", (cam_dir / "timestamps.npy").string()), cam_dir / "timestamps.npy", "depth")};
    require_increasing(s.color, (cam_dir / "timestamps.npy").string(), "color");
    require_increasing(s.depth, (cam_dir / "timestamps.npy").string(), "depth");
    cam.color_video_frames = static_cast<int64_t>(s.color.size());
    cam.depth_video_frames = static_cast<int64_t>(s.depth.size());
    for (const auto& [video, expected] : {std::pair{cam.color_video, s.color.size()}, std::pair{cam.depth_video, s.depth.size()}}) {
      cv::VideoCapture cap(video.string(), cv::CAP_FFMPEG);
      if (!cap.isOpened()) throw Error("cannot open video (truncated or not an mp4)", ErrorContext{video.string(), {}, {}, "re-download it"});
      const auto frames = static_cast<int64_t>(cap.get(cv::CAP_PROP_FRAME_COUNT));
      if (frames != static_cast<int64_t>(expected))
        throw Error("mismatched frame counts: video has " + std::to_string(frames) + " frames, timestamps.npy lists " + std::to_string(expected),
                    ErrorContext{video.string(), {}, {}, "the video or its timestamps are incomplete"});
      if (video == cam.color_video) {
        cam.info.width = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_WIDTH));
        cam.info.height = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_HEIGHT));
      }
    }
    auto k = calib.K.find(serial);
    if (k == calib.K.end())
      throw Error("camera " + serial + " has no intrinsics", ErrorContext{(calib_dir / "intrinsics.npy").string(), {}, serial, {}});
    cam.info.K = k->second;
    if (std::string note = fit_intrinsics(cam.info); !note.empty()) plan.notes.push_back(note);
    try {
      cam.info.depth_scale = depth_scale_for(serial, options.depth_scale_overrides);
    } catch (const Error& e) {
      throw e.with_context(ErrorContext{cam_dir.string(), {}, {}, {}});
    }
    cam.depth_times_four = !serial.empty() && serial[0] == 'f';
    // Extrinsics from the same TCP seen in both frames: T_base_cam = T_base_tcp * inv(T_cam_tcp).
    const PoseSamples in_base = read_pose_list(entry_for(*tcp_base, serial, tf / "tcp_base.npy"), tf / "tcp_base.npy", serial);
    const PoseSamples in_cam = read_pose_list(entry_for(*tcp_cam, serial, tf / "tcp.npy"), tf / "tcp.npy", serial);
    if (in_base.poses.empty() || in_cam.poses.empty() || in_base.timestamps[0] != in_cam.timestamps[0])
      throw Error("tcp.npy and tcp_base.npy do not share samples", ErrorContext{(tf / "tcp.npy").string(), {}, serial, {}});
    auto base_cam_at = [&](size_t i) {
      return Eigen::Matrix4d(pose7_to_matrix(in_base.poses[i]) * rigid_inverse(pose7_to_matrix(in_cam.poses[i])));
    };
    const size_t last = std::min(in_base.poses.size(), in_cam.poses.size()) - 1;
    if ((base_cam_at(0).topRightCorner<3, 1>() - base_cam_at(last).topRightCorner<3, 1>()).norm() > 0.01) {
      cam.info.wrist = true;  // moves with the arm: constant camera-TCP offset instead
      cam.info.T_tcp_cam = rigid_inverse(pose7_to_matrix(in_cam.poses[0]));
    } else {
      cam.info.T_base_cam = base_cam_at(0);
    }
    plan.cameras.push_back(std::move(cam));
    cam_streams.push_back(std::move(s));
  }

  const std::string& ref = serials[0];
  const PoseSamples tcp = read_pose_list(entry_for(*tcp_base, ref, tf / "tcp_base.npy"), tf / "tcp_base.npy", ref);
  const auto grip = timed_entries(entry_for(*gripper, ref, tf / "gripper.npy"), tf / "gripper.npy");
  std::vector<int64_t> grip_ts;
  for (const auto& g : grip) grip_ts.push_back(g.first);
  std::vector<std::pair<int64_t, const Value*>> joints;
  std::vector<int64_t> joint_ts;
  if (joint && joint->find(ref)) {
    joints = timed_entries(*joint->find(ref), tf / "joint.npy");
    for (const auto& j : joints) joint_ts.push_back(j.first);
  }

  std::vector<int64_t> reference;
  for (size_t i = 0; i < cam_streams[0].color.size(); ++i) {
    if (cam_streams[0].color[i] > finish_time) ++plan.dropped["after finish_time"];
    else reference.push_back(cam_streams[0].color[i]);
  }
  std::vector<Stream> streams;
  streams.push_back({"depth " + ref, cam_streams[0].depth});
  for (size_t c = 1; c < serials.size(); ++c) {
    streams.push_back({"camera " + serials[c], cam_streams[c].color});
    streams.push_back({"depth " + serials[c], cam_streams[c].depth});
  }
  const size_t tcp_stream = streams.size();
  streams.push_back({"tcp", tcp.timestamps});
  streams.push_back({"gripper", grip_ts});
  const bool has_joints = !joint_ts.empty();
  if (has_joints) streams.push_back({"joints", joint_ts});
  const SyncResult sync = synchronize(reference, streams, options.sync_tolerance_ms);
  for (const auto& [k, v] : sync.dropped) plan.dropped[k] += v;
  if (sync.reference_index.empty()) throw Error("no frame survives synchronisation", in_file(dir.string()));

  for (size_t k = 0; k < sync.reference_index.size(); ++k) {
    const size_t r = sync.reference_index[k];
    plan.timestamp_ms.push_back(reference[r]);
    for (size_t c = 0; c < serials.size(); ++c) {
      const size_t color_idx = c == 0 ? r : sync.matched[2 * c - 1][k];
      const size_t depth_idx = sync.matched[c == 0 ? 0 : 2 * c][k];
      plan.cameras[c].timestamp_ms.push_back(cam_streams[c].color[color_idx]);
      plan.cameras[c].color_video_index.push_back(static_cast<int64_t>(color_idx));
      plan.cameras[c].depth_video_index.push_back(static_cast<int64_t>(depth_idx));
    }
    plan.tcp_pose.push_back(tcp.poses[sync.matched[tcp_stream][k]]);
    const Value& g = *grip[sync.matched[tcp_stream + 1][k]].second;
    const Value* width = g.find("gripper_info") ? g.find("gripper_info") : g.find("gripper_command");
    if (!width) throw Error("gripper entry lacks gripper_info and gripper_command", ErrorContext{(tf / "gripper.npy").string(), reference[r], "gripper", {}});
    const double width_mm = width->as_doubles((tf / "gripper.npy").string()).at(0);
    if (!std::isfinite(width_mm)) throw Error("gripper width is NaN", ErrorContext{(tf / "gripper.npy").string(), reference[r], "gripper", {}});
    plan.gripper_width_m.push_back(std::max(0.0, width_mm / 1000.0));
    // With both recorded, the command is kept beside the measured width (a closing gripper stops
    // on the object, short of its command), as the store's gripper_command_m.
    if (const Value* command = g.find("gripper_command"); command && g.find("gripper_info")) {
      const double command_mm = command->as_doubles((tf / "gripper.npy").string()).at(0);
      if (!std::isfinite(command_mm))
        throw Error("gripper command is NaN", ErrorContext{(tf / "gripper.npy").string(), reference[r], "gripper_command", {}});
      plan.gripper_command_m.push_back(std::max(0.0, command_mm / 1000.0));
    }
    if (has_joints) plan.joints.push_back(joints[sync.matched[tcp_stream + 2][k]].second->as_doubles((tf / "joint.npy").string()));
  }
  // Commands only where some entries lack gripper_info: the width alone is the consistent record.
  if (plan.gripper_command_m.size() != plan.gripper_width_m.size()) plan.gripper_command_m.clear();
  // Each video is streamed once in order, so duplicate picks must stay non-decreasing.
  for (auto& c : plan.cameras)
    if (!std::is_sorted(c.color_video_index.begin(), c.color_video_index.end()) ||
        !std::is_sorted(c.depth_video_index.begin(), c.depth_video_index.end()))
      throw Error("camera timestamps interleave non-monotonically", in_file(c.color_video.string()));
  if (has_joints)
    for (const auto& j : plan.joints)
      if (j.size() != plan.joints[0].size()) throw Error("joint vectors change length", in_file((tf / "joint.npy").string()));

  store::EpisodeMeta& m = plan.meta;
  m.name = plan.name;
  m.task = meta.value("task", std::string());
  if (m.task.empty()) {
    const std::string n = plan.name;  // task_XXXX_user_XXXX_scene_XXXX_cfg_XXXX
    m.task = n.substr(0, std::min(n.size(), n.find("_user")));
  }
  m.rating = meta.value("rating", -1);
  m.success = m.rating < 0 || m.rating >= 2;
  m.finish_time_ms = finish_time == INT64_MAX ? plan.timestamp_ms.back() : finish_time;
  m.source = fs::absolute(dir).string();
  m.calib_id = std::to_string(calib_ts);
  return plan;
}

}  // namespace histpol::ingest
