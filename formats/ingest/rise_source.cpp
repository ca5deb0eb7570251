// Reader for the RISE / RH20T image layout: calib/<ts>/ pickled dicts, timestamp.txt,
// metadata.json, cam_<serial>/{color,depth}/<ms>.png and per-frame tcp / gripper_command NPYs.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <optional>
#include <nlohmann/json.hpp>

#include "formats/image/png_check.hpp"
#include "formats/ingest/episode_plan.hpp"
#include "formats/ingest/sync.hpp"
#include "formats/npy/npy.hpp"
#include "formats/rise/rise_layout.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"

namespace histpol::ingest {
namespace fs = std::filesystem;

namespace {

bool is_rise_episode(const fs::path& dir) {
  if (!fs::exists(dir / "timestamp.txt") && !fs::exists(dir / "metadata.json")) return false;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && e.path().filename().string().rfind("cam_", 0) == 0 && fs::is_directory(e.path() / "color"))
      return true;
  return false;
}

struct TimedFiles {
  std::vector<int64_t> timestamps;
  std::vector<fs::path> files;
};

TimedFiles list_timed(const fs::path& dir, const std::string& extension) {
  TimedFiles out;
  std::vector<std::pair<int64_t, fs::path>> entries;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file() || e.path().extension() != extension) continue;
    entries.emplace_back(parse_timestamp_stem(e.path()), e.path());
  }
  std::sort(entries.begin(), entries.end());
  for (size_t i = 1; i < entries.size(); ++i)
    if (entries[i].first == entries[i - 1].first)
      throw Error("two files share timestamp " + std::to_string(entries[i].first),
                  ErrorContext{entries[i].second.string(), entries[i].first, {}, "remove the duplicate"});
  for (auto& [t, p] : entries) {
    out.timestamps.push_back(t);
    out.files.push_back(std::move(p));
  }
  return out;
}

struct LowdimSamples {
  std::vector<int64_t> timestamps;
  std::vector<std::vector<double>> values;
  std::vector<fs::path> files;
};

LowdimSamples read_lowdim(const fs::path& dir, size_t min_values, const std::string& field) {
  LowdimSamples s;
  const TimedFiles files = list_timed(dir, ".npy");
  for (size_t i = 0; i < files.files.size(); ++i) {
    const auto values = npy::read(files.files[i]).values<double>(files.files[i].string());
    if (values.size() < min_values)
      throw Error(field + " needs at least " + std::to_string(min_values) + " values, found " + std::to_string(values.size()),
                  ErrorContext{files.files[i].string(), files.timestamps[i], field, {}});
    s.values.push_back(values);
  }
  s.timestamps = files.timestamps;
  s.files = files.files;
  return s;
}

// The episode's `name`/ folder, beside the camera folders or inside one of them; empty if none.
std::optional<fs::path> lowdim_dir(const fs::path& episode, const std::vector<std::string>& serials, const std::string& name) {
  if (fs::is_directory(episode / name)) return episode / name;
  for (const auto& s : serials)
    if (fs::is_directory(episode / ("cam_" + s) / name)) return episode / ("cam_" + s) / name;
  return std::nullopt;
}

fs::path find_lowdim_dir(const fs::path& episode, const std::vector<std::string>& serials, const std::string& name) {
  if (std::optional<fs::path> dir = lowdim_dir(episode, serials, name)) return *dir;
  throw Error("missing " + name + "/ folder", ErrorContext{(episode / name).string(), {}, name,
                                                          "RISE episodes keep " + name + "/<ms>.npy beside the camera folders or inside cam_<serial>/"});
}

nlohmann::json read_metadata(const fs::path& path) {
  if (!fs::exists(path))
    throw Error("missing metadata.json", ErrorContext{path.string(), {}, {}, "every RISE episode needs metadata.json with finish_time"});
  try {
    return nlohmann::json::parse(read_file(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("invalid metadata.json: ") + e.what(), in_file(path.string()));
  }
}

}  // namespace

fs::path find_calib_root(const fs::path& episode_dir) {
  for (fs::path p = fs::absolute(episode_dir); p.has_parent_path() && p != p.parent_path(); p = p.parent_path())
    if (fs::is_directory(p / "calib")) return p / "calib";
  throw Error("no calib/ folder found above the episode", ErrorContext{episode_dir.string(), {}, {},
                                                                       "put the task's calib/<timestamp>/ folders next to the episodes"});
}

int64_t parse_timestamp_stem(const fs::path& file) {
  const std::string stem = file.stem().string();
  try {
    size_t used = 0;
    const long long v = std::stoll(stem, &used);
    if (used == stem.size() && v >= 0) return v;
  } catch (...) {
  }
  throw Error("file name is not a millisecond timestamp", ErrorContext{file.string(), {}, {}, "frames are named <ms>.png / <ms>.npy"});
}

std::string fit_intrinsics(store::CameraInfo& cam) {
  // RISE/RH20T intrinsics are for 1280x720 whatever size the frames were saved at; the principal
  // point (near the centre) tells the calibrated width, snapped to a standard sensor width.
  const double ratio_x = cam.width / (2.0 * cam.K(0, 2));
  if (std::abs(ratio_x - 1) < 0.1) return "";
  constexpr double kWidths[] = {320, 424, 480, 640, 848, 960, 1024, 1280, 1920, 2048};
  double calibrated = kWidths[0];
  for (double w : kWidths)
    if (std::abs(w - 2 * cam.K(0, 2)) < std::abs(calibrated - 2 * cam.K(0, 2))) calibrated = w;
  const double scale = cam.width / calibrated;
  const double ratio_y = cam.height / (2.0 * cam.K(1, 2));
  if (std::abs(ratio_y - scale) > 0.1 * scale) return "";
  cam.K.topRows<2>() *= scale;
  return "camera " + cam.serial + ": intrinsics scaled by " + std::to_string(scale) + " to match " +
         std::to_string(cam.width) + "x" + std::to_string(cam.height) + " frames";
}

double depth_scale_for(const std::string& serial, const std::map<std::string, double>& overrides) {
  if (auto it = overrides.find(serial); it != overrides.end()) return it->second;
  if (!serial.empty() && serial[0] == 'f') return 4000.0;  // L515: quarter millimetres
  if (!serial.empty() && std::all_of(serial.begin(), serial.end(), ::isdigit)) return 1000.0;  // D400: mm
  throw Error("unknown depth scale for camera " + serial, ErrorContext{"", {}, serial,
                                                                        "pass --depth-scale " + serial + "=1000 (units per metre)"});
}

std::vector<SourceEpisode> discover_episodes(const fs::path& root, const std::function<bool(const fs::path&)>& is_episode) {
  if (!fs::is_directory(root)) throw Error("source is not a directory", in_file(root.string()));
  if (is_episode(root)) return {{root.filename().string(), root}};
  std::vector<fs::path> dirs;
  for (auto it = fs::recursive_directory_iterator(root); it != fs::recursive_directory_iterator(); ++it) {
    if (!it->is_directory()) continue;
    const std::string name = it->path().filename().string();
    if (name == "calib" || name.rfind("cam_", 0) == 0) {
      it.disable_recursion_pending();
      continue;
    }
    if (is_episode(it->path())) dirs.push_back(it->path());
  }
  std::sort(dirs.begin(), dirs.end());
  std::vector<SourceEpisode> out;
  for (const auto& d : dirs) out.push_back({d.filename().string(), d});
  return out;
}

std::vector<SourceEpisode> discover_rise(const fs::path& root) { return discover_episodes(root, is_rise_episode); }

EpisodePlan plan_rise(const SourceEpisode& source, const IngestOptions& options) {
  EpisodePlan plan;
  plan.name = source.name;
  plan.source = source.dir;
  const fs::path& dir = source.dir;

  // Calibration: timestamp.txt names the calib folder.
  const fs::path ts_txt = dir / "timestamp.txt";
  if (!fs::exists(ts_txt)) throw Error("missing timestamp.txt", ErrorContext{ts_txt.string(), {}, {}, "its first line names the calib/<ts> folder"});
  std::string calib_id;
  {
    std::ifstream in(ts_txt);
    std::getline(in, calib_id);
    while (!calib_id.empty() && std::isspace(static_cast<unsigned char>(calib_id.back()))) calib_id.pop_back();
  }
  const fs::path calib_dir = find_calib_root(dir) / calib_id;
  if (calib_id.empty() || !fs::is_directory(calib_dir))
    throw Error("missing calibration '" + calib_id + "'", ErrorContext{calib_dir.string(), {}, "calib",
                                                                      "copy calib/" + calib_id + "/ from the recording machine"});
  const rise::Calibration calib = rise::read_calibration(calib_dir);

  const nlohmann::json meta = read_metadata(dir / "metadata.json");
  if (!meta.contains("finish_time"))
    throw Error("metadata.json lacks finish_time", ErrorContext{(dir / "metadata.json").string(), {}, "finish_time", {}});
  const int64_t finish_time = meta.at("finish_time").get<int64_t>();

  // Cameras: the episode's cam_<serial> folders that the calibration knows (and --camera picks).
  std::vector<std::string> serials;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (!e.is_directory() || name.rfind("cam_", 0) != 0 || !fs::is_directory(e.path() / "color")) continue;
    const std::string serial = name.substr(4);
    if (!options.cameras.empty() && std::find(options.cameras.begin(), options.cameras.end(), serial) == options.cameras.end()) continue;
    serials.push_back(serial);
  }
  std::sort(serials.begin(), serials.end());
  // The first fixed camera is the episode clock.
  std::stable_partition(serials.begin(), serials.end(), [&](const std::string& s) { return s != options.inhand_serial; });
  for (const auto& wanted : options.cameras)
    if (std::find(serials.begin(), serials.end(), wanted) == serials.end())
      throw Error("camera " + wanted + " not found", ErrorContext{dir.string(), {}, "cam_" + wanted, "check --camera"});
  if (serials.empty()) throw Error("episode has no camera folders", ErrorContext{dir.string(), {}, {}, "expected cam_<serial>/color/"});

  std::vector<TimedFiles> colors, depths;
  for (const auto& serial : serials) {
    const fs::path cam_dir = dir / ("cam_" + serial);
    if (!fs::is_directory(cam_dir / "depth"))
      throw Error("missing depth folder", ErrorContext{(cam_dir / "depth").string(), {}, "depth", "RISE episodes need depth/<ms>.png"});
    colors.push_back(list_timed(cam_dir / "color", ".png"));
    depths.push_back(list_timed(cam_dir / "depth", ".png"));
    if (colors.back().timestamps.size() != depths.back().timestamps.size())
      throw Error("mismatched frame counts: " + std::to_string(colors.back().timestamps.size()) + " colour vs " +
                      std::to_string(depths.back().timestamps.size()) + " depth frames",
                  ErrorContext{cam_dir.string(), {}, "depth", "every colour frame needs a depth frame of the same name"});
    if (colors.back().timestamps != depths.back().timestamps)
      throw Error("colour and depth frame names differ", ErrorContext{cam_dir.string(), {}, "depth", {}});
    if (colors.back().timestamps.empty()) throw Error("camera has no frames", in_file((cam_dir / "color").string()));
  }

  const LowdimSamples tcp = read_lowdim(find_lowdim_dir(dir, serials, "tcp"), 7, "tcp");
  const LowdimSamples gripper = read_lowdim(find_lowdim_dir(dir, serials, "gripper_command"), 1, "gripper_command");
  // The measured width, when the recorder kept it apart from the command (histpol sim record
  // does; RISE's own recordings keep only the command, which then stands for both).
  std::optional<LowdimSamples> gripper_info;
  if (const std::optional<fs::path> info_dir = lowdim_dir(dir, serials, "gripper_info"))
    gripper_info = read_lowdim(*info_dir, 1, "gripper_info");

  // Episode clock: the reference camera's frames up to finish_time.
  std::vector<int64_t> reference;
  for (int64_t t : colors[0].timestamps) {
    if (t > finish_time) ++plan.dropped["after finish_time"];
    else reference.push_back(t);
  }
  std::vector<Stream> streams;
  for (size_t c = 1; c < serials.size(); ++c) streams.push_back({"camera " + serials[c], colors[c].timestamps});
  streams.push_back({"tcp", tcp.timestamps});
  streams.push_back({"gripper", gripper.timestamps});
  if (gripper_info) streams.push_back({"gripper_info", gripper_info->timestamps});
  const SyncResult sync = synchronize(reference, streams, options.sync_tolerance_ms);
  for (const auto& [k, v] : sync.dropped) plan.dropped[k] += v;
  if (sync.reference_index.empty())
    throw Error("no frame survives synchronisation", ErrorContext{dir.string(), {}, {}, "check the timestamps of cameras, tcp and gripper"});

  // Cameras with their calibration.
  const Eigen::Matrix4d T_tcp_icam = rigid_inverse(rise::default_T_icam_tcp());
  for (size_t c = 0; c < serials.size(); ++c) {
    CameraPlan cam;
    cam.info.serial = serials[c];
    auto k = calib.K.find(serials[c]);
    if (k == calib.K.end())
      throw Error("camera " + serials[c] + " has no intrinsics", ErrorContext{(calib_dir / "intrinsics.npy").string(), {}, serials[c], "add it to the calibration"});
    cam.info.K = k->second;
    if (serials[c] == options.inhand_serial) {
      cam.info.wrist = true;
      cam.info.T_tcp_cam = T_tcp_icam;
    } else {
      cam.info.T_base_cam = rise::T_base_cam(calib, serials[c], options.inhand_serial);
    }
    try {
      cam.info.depth_scale = depth_scale_for(serials[c], options.depth_scale_overrides);
    } catch (const Error& e) {
      throw e.with_context(ErrorContext{(dir / ("cam_" + serials[c])).string(), {}, {}, {}});
    }
    const std::string first = read_file(colors[c].files[0]);
    const image::PngInfo info = image::check_png(std::span(reinterpret_cast<const uint8_t*>(first.data()), first.size()),
                                                 colors[c].files[0].string());
    cam.info.width = info.width;
    cam.info.height = info.height;
    if (std::string note = fit_intrinsics(cam.info); !note.empty()) plan.notes.push_back(note);
    plan.cameras.push_back(std::move(cam));
  }

  for (size_t k = 0; k < sync.reference_index.size(); ++k) {
    const size_t r = sync.reference_index[k];
    const int64_t t = reference[r];
    plan.timestamp_ms.push_back(t);
    for (size_t c = 0; c < serials.size(); ++c) {
      const size_t idx = c == 0 ? r : sync.matched[c - 1][k];
      plan.cameras[c].timestamp_ms.push_back(colors[c].timestamps[idx]);
      plan.cameras[c].color_files.push_back(colors[c].files[idx]);
      plan.cameras[c].depth_files.push_back(depths[c].files[idx]);
    }
    const size_t ti = sync.matched[serials.size() - 1][k];
    const size_t gi = sync.matched[serials.size()][k];
    Pose7 pose;
    for (int i = 0; i < 7; ++i) pose[i] = tcp.values[ti][static_cast<size_t>(i)];
    if (!pose.allFinite())
      throw Error("TCP pose holds NaN or Inf", ErrorContext{tcp.files[ti].string(), tcp.timestamps[ti], "tcp", "re-record or drop this episode"});
    if (std::abs(quaternion_norm(pose) - 1) > kUnitQuaternionTolerance)
      throw Error("TCP quaternion is not unit (norm " + std::to_string(quaternion_norm(pose)) + ")",
                  ErrorContext{tcp.files[ti].string(), tcp.timestamps[ti], "tcp", "quaternions are stored w, x, y, z"});
    plan.tcp_pose.push_back(pose);
    auto width_m = [](const LowdimSamples& s, size_t i, const std::string& field) {
      const double permillage = s.values[i][0];
      if (!std::isfinite(permillage) || permillage < -1 || permillage > 1100)
        throw Error(field + " " + std::to_string(permillage) + " is not a Dahuan permillage (0-1000)",
                    ErrorContext{s.files[i].string(), s.timestamps[i], field, {}});
      return std::max(0.0, rise::dahuan_permillage_to_m(permillage));
    };
    const double command = width_m(gripper, gi, "gripper_command");
    if (gripper_info) {
      plan.gripper_width_m.push_back(width_m(*gripper_info, sync.matched[serials.size() + 1][k], "gripper_info"));
      plan.gripper_command_m.push_back(command);
    } else {
      plan.gripper_width_m.push_back(command);
    }
  }

  store::EpisodeMeta& m = plan.meta;
  m.name = plan.name;
  m.task = meta.value("task", std::string());
  if (m.task.empty()) m.task = dir.parent_path().filename().string();
  m.rating = meta.value("rating", -1);
  m.success = m.rating < 0 || m.rating >= 2;
  m.finish_time_ms = finish_time;
  m.source = fs::absolute(dir).string();
  m.calib_id = calib_id;
  if (meta.contains("robot_start_time")) {
    const int64_t start = meta.at("robot_start_time").get<int64_t>();
    m.robot_start_index = std::lower_bound(plan.timestamp_ms.begin(), plan.timestamp_ms.end(), start) - plan.timestamp_ms.begin();
  }
  for (const auto& c : plan.cameras) m.cameras.push_back(c.info);
  return plan;
}

}  // namespace histpol::ingest
