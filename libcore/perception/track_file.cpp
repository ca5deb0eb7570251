// Track-file (de)serialisation on histpol's safetensors reader/writer.
#include "libcore/perception/track_file.hpp"

#include <cstring>

#include "formats/safetensors/safetensors.hpp"
#include "libcore/base/error.hpp"

namespace histpol::perception {
namespace fs = std::filesystem;
namespace st = histpol::safetensors;

namespace {
template <typename T>
std::span<const uint8_t> bytes_of(const std::vector<T>& v) {
  return {reinterpret_cast<const uint8_t*>(v.data()), v.size() * sizeof(T)};
}
template <typename T>
std::vector<T> copy_tensor(const st::TensorView& t, std::vector<int64_t> shape, const std::string& where) {
  if (t.shape != shape) throw Error("tensor '" + t.name + "' has an unexpected shape", ErrorContext{where, {}, t.name, "re-run histpol track"});
  std::vector<T> out(t.nbytes / sizeof(T));
  std::memcpy(out.data(), t.data, t.nbytes);
  return out;
}
}  // namespace

fs::path track_file_path(const fs::path& episode_dir, const std::string& variant) {
  return episode_dir / ("tracks_" + variant + ".safetensors");
}

void write_tracks(const fs::path& path, const TrackSet& t) {
  const int64_t N = t.num_objects(), K = t.points_per_object, T = t.frames;
  if (t.points.size() != static_cast<size_t>(N * K * T * 3) || t.visible.size() != static_cast<size_t>(N * K * T))
    throw Error("track arrays disagree with N, K, T", in_file(path.string()));
  std::map<std::string, std::string> meta = {
      {"format_version", "1"},
      {"objects", nlohmann::json(t.objects).dump()},
      {"tracker", t.tracker.dump()},
      {"config_hash", t.config_hash},
      {"camera", t.camera},
      {"robot_start_index", std::to_string(t.robot_start_index)},
  };
  st::write(path,
            {{"points", st::Dtype::kF32, {N, K, T, 3}, bytes_of(t.points)},
             {"points_cam", st::Dtype::kF32, {N, K, T, 3}, bytes_of(t.points_cam)},
             {"visible", st::Dtype::kU8, {N, K, T}, bytes_of(t.visible)},
             {"query_px", st::Dtype::kF32, {N, K, 2}, bytes_of(t.query_px)},
             {"timestamp_ms", st::Dtype::kI64, {T}, bytes_of(t.timestamp_ms)}},
            meta);
}

TrackSet read_tracks(const fs::path& path) {
  if (!fs::exists(path)) throw Error("no track file", ErrorContext{path.string(), {}, {}, "run histpol track on the store first"});
  const st::File f = st::File::read(path);
  const std::string where = path.string();
  TrackSet t;
  try {
    const auto& m = f.metadata();
    t.objects = nlohmann::json::parse(m.at("objects")).get<std::vector<std::string>>();
    t.tracker = nlohmann::json::parse(m.at("tracker"));
    t.config_hash = m.at("config_hash");
    t.camera = m.at("camera");
    t.robot_start_index = std::stoll(m.at("robot_start_index"));
  } catch (const std::exception& e) {
    throw Error(std::string("track file metadata is incomplete: ") + e.what(), ErrorContext{where, {}, "__metadata__", "re-run histpol track"});
  }
  const st::TensorView& points = f.at("points");
  if (points.shape.size() != 4 || points.shape[3] != 3) throw Error("points must be [N, K, T, 3]", ErrorContext{where, {}, "points", {}});
  const int64_t N = points.shape[0], K = points.shape[1], T = points.shape[2];
  if (N != static_cast<int64_t>(t.objects.size())) throw Error("object names disagree with points", ErrorContext{where, {}, "objects", {}});
  t.points_per_object = static_cast<int>(K);
  t.frames = static_cast<int>(T);
  t.points = copy_tensor<float>(points, {N, K, T, 3}, where);
  t.points_cam = copy_tensor<float>(f.at("points_cam"), {N, K, T, 3}, where);
  t.visible = copy_tensor<uint8_t>(f.at("visible"), {N, K, T}, where);
  t.query_px = copy_tensor<float>(f.at("query_px"), {N, K, 2}, where);
  t.timestamp_ms = copy_tensor<int64_t>(f.at("timestamp_ms"), {T}, where);
  return t;
}

std::string stored_config_hash(const fs::path& path) {
  if (!fs::exists(path)) return "";
  try {
    const st::File f = st::File::read(path);
    auto it = f.metadata().find("config_hash");
    return it == f.metadata().end() ? "" : it->second;
  } catch (const Error&) {
    return "";
  }
}

}  // namespace histpol::perception
