// JSON (de)serialisation of the store metadata, with errors naming the file and field.
#include "formats/store/store_types.hpp"

#include <cstdio>

#include "libcore/base/error.hpp"

namespace histpol::store {
using nlohmann::json;

namespace {
template <int R, int C>
json matrix_json(const Eigen::Matrix<double, R, C>& M) {
  json rows = json::array();
  for (int r = 0; r < R; ++r) {
    json row = json::array();
    for (int c = 0; c < C; ++c) row.push_back(M(r, c));
    rows.push_back(row);
  }
  return rows;
}

template <int R, int C>
Eigen::Matrix<double, R, C> matrix_from(const json& j, const std::string& where, const std::string& field) {
  Eigen::Matrix<double, R, C> M;
  if (!j.is_array() || j.size() != R) throw Error("expected a " + std::to_string(R) + "x" + std::to_string(C) + " matrix", ErrorContext{where, {}, field, {}});
  for (int r = 0; r < R; ++r) {
    if (!j[r].is_array() || j[r].size() != C) throw Error("malformed matrix row", ErrorContext{where, {}, field, {}});
    for (int c = 0; c < C; ++c) M(r, c) = j[r][c].get<double>();
  }
  return M;
}

template <typename T>
T field(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key)) throw Error(std::string("missing field '") + key + "'", ErrorContext{where, {}, key, "the store was not written by histpol ingest, or is damaged"});
  try {
    return j.at(key).get<T>();
  } catch (const json::exception& e) {
    throw Error(std::string("field '") + key + "' has the wrong type", ErrorContext{where, {}, key, {}});
  }
}
}  // namespace

json to_json(const CameraInfo& c) {
  json j;
  j["serial"] = c.serial;
  j["width"] = c.width;
  j["height"] = c.height;
  j["K"] = matrix_json<3, 3>(c.K);
  j["mount"] = c.wrist ? "wrist" : "fixed";
  if (c.wrist) j["T_tcp_cam"] = matrix_json<4, 4>(c.T_tcp_cam);
  else j["T_base_cam"] = matrix_json<4, 4>(c.T_base_cam);
  j["depth_scale"] = c.depth_scale;
  j["fps"] = c.fps;
  return j;
}

CameraInfo camera_from_json(const json& j, const std::string& where) {
  CameraInfo c;
  c.serial = field<std::string>(j, "serial", where);
  c.width = field<int>(j, "width", where);
  c.height = field<int>(j, "height", where);
  c.K = matrix_from<3, 3>(j.at("K"), where, "K");
  c.wrist = field<std::string>(j, "mount", where) == "wrist";
  if (c.wrist) c.T_tcp_cam = matrix_from<4, 4>(j.at("T_tcp_cam"), where, "T_tcp_cam");
  else c.T_base_cam = matrix_from<4, 4>(j.at("T_base_cam"), where, "T_base_cam");
  c.depth_scale = field<double>(j, "depth_scale", where);
  c.fps = field<double>(j, "fps", where);
  return c;
}

json to_json(const Manifest& m) {
  json j;
  j["format"] = "histpol-episode-store";
  j["schema_version"] = m.schema_version;
  j["robot"] = m.robot;
  j["source_format"] = m.source_format;
  j["color_encoding"] = m.color_encoding;
  j["cameras"] = json::array();
  for (const auto& c : m.cameras) j["cameras"].push_back(to_json(c));
  return j;
}

Manifest manifest_from_json(const json& j, const std::string& where) {
  Manifest m;
  m.schema_version = field<int>(j, "schema_version", where);
  if (m.schema_version != kSchemaVersion)
    throw Error("unsupported store schema version " + std::to_string(m.schema_version),
                ErrorContext{where, {}, "schema_version", "this histpol reads version " + std::to_string(kSchemaVersion)});
  m.robot = field<std::string>(j, "robot", where);
  m.source_format = field<std::string>(j, "source_format", where);
  m.color_encoding = field<std::string>(j, "color_encoding", where);
  for (const auto& c : field<json>(j, "cameras", where)) m.cameras.push_back(camera_from_json(c, where));
  return m;
}

json to_json(const EpisodeMeta& e) {
  json j;
  j["name"] = e.name;
  j["task"] = e.task;
  j["success"] = e.success;
  j["rating"] = e.rating;
  j["finish_time_ms"] = e.finish_time_ms;
  j["robot_start_index"] = e.robot_start_index;
  j["num_frames"] = e.num_frames;
  j["joints_dim"] = e.joints_dim;
  j["gripper_command"] = e.gripper_command;
  j["source"] = e.source;
  j["calib_id"] = e.calib_id;
  j["cameras"] = json::array();
  for (const auto& c : e.cameras) j["cameras"].push_back(to_json(c));
  j["dropped_frames"] = e.dropped_frames;
  return j;
}

EpisodeMeta episode_from_json(const json& j, const std::string& where) {
  EpisodeMeta e;
  e.name = field<std::string>(j, "name", where);
  e.task = field<std::string>(j, "task", where);
  e.success = field<bool>(j, "success", where);
  e.rating = field<int>(j, "rating", where);
  e.finish_time_ms = field<int64_t>(j, "finish_time_ms", where);
  e.robot_start_index = field<int64_t>(j, "robot_start_index", where);
  e.num_frames = field<int64_t>(j, "num_frames", where);
  e.joints_dim = field<int>(j, "joints_dim", where);
  e.gripper_command = j.value("gripper_command", false);  // absent in stores written before commands were kept
  e.source = field<std::string>(j, "source", where);
  e.calib_id = field<std::string>(j, "calib_id", where);
  for (const auto& c : field<json>(j, "cameras", where)) e.cameras.push_back(camera_from_json(c, where));
  e.dropped_frames = field<std::map<std::string, int64_t>>(j, "dropped_frames", where);
  return e;
}

std::string camera_dir(const std::string& serial) { return "cam_" + serial; }

std::string frame_file(int64_t index) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06lld.png", static_cast<long long>(index));
  return buf;
}

}  // namespace histpol::store
