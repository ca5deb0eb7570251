// Writing and checking export bundles.
#include "libcore/policy/bundle.hpp"

#include <zlib.h>

#include <algorithm>

#include "formats/npy/npy_mmap.hpp"
#include "formats/safetensors/safetensors.hpp"
#include "formats/store/store.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/nn/state_dict.hpp"
#include "libcore/perception/track_file.hpp"
#include "libcore/perception/track_stage.hpp"

namespace histpol::policy {
namespace fs = std::filesystem;

namespace {

uint32_t crc32_of(const std::string& bytes) {
  return static_cast<uint32_t>(::crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size())));
}

nlohmann::json parse_json_file(const fs::path& path, const std::string& hint) {
  if (!fs::exists(path)) throw Error("missing file", ErrorContext{path.string(), {}, {}, hint});
  try {
    return nlohmann::json::parse(read_file(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("invalid JSON: ") + e.what(), ErrorContext{path.string(), {}, {}, hint});
  }
}

std::vector<double> flat(const Eigen::MatrixXd& m) {  // row-major
  std::vector<double> v;
  for (int r = 0; r < m.rows(); ++r)
    for (int c = 0; c < m.cols(); ++c) v.push_back(m(r, c));
  return v;
}

template <int R, int C>
Eigen::Matrix<double, R, C> matrix_from(const nlohmann::json& j, const std::string& where, const std::string& field) {
  if (!j.is_array() || j.size() != static_cast<size_t>(R * C))
    throw Error("'" + field + "' must hold " + std::to_string(R * C) + " numbers", ErrorContext{where, {}, field, "re-export the bundle"});
  Eigen::Matrix<double, R, C> m;
  for (int r = 0; r < R; ++r)
    for (int c = 0; c < C; ++c) m(r, c) = j[static_cast<size_t>(r * C + c)].get<double>();
  return m;
}

// The fields every bundle camera has: serial, image size and intrinsics.
BundleCamera camera_from(const nlohmann::json& j, const std::string& where, const std::string& field) {
  BundleCamera c;
  c.serial = j.at("serial");
  c.width = j.at("width");
  c.height = j.at("height");
  c.K = matrix_from<3, 3>(j.at("K"), where, field + ".K");
  return c;
}

}  // namespace

ExportSummary export_bundle(const ExportOptions& o) {
  const fs::path config_path = o.run / "config.json";
  const nlohmann::json run = parse_json_file(config_path, "pass a run directory made by histpol train");
  if (run.value("format", "") != "histpol-run") throw Error("not a histpol run", ErrorContext{config_path.string(), {}, "format", {}});
  const fs::path weights = o.weights.empty() ? o.run / "model.safetensors" : o.weights;
  if (!fs::exists(weights))
    throw Error("the run has not finished (no model.safetensors)",
                ErrorContext{o.run.string(), {}, {}, "finish it with histpol train --resume, or export its newest checkpoint with --checkpoint"});
  const PolicyConfig config = PolicyConfig::from_json(run.at("policy"), config_path.string());
  const nlohmann::json& ds = run.at("dataset").at("config");
  const fs::path ds_dir = run.at("dataset").at("path").get<std::string>();
  const auto& episodes = ds.at("episodes");
  if (episodes.empty()) throw Error("the run's dataset lists no episodes", in_file(config_path.string()));
  const nlohmann::json& e0 = episodes.at(0);

  // Camera, control rate and tracker settings come from the source store and its track files.
  const fs::path store_dir = ds.at("store").get<std::string>();
  if (!fs::exists(store_dir / "manifest.json"))
    throw Error("the run's episode store is gone", ErrorContext{store_dir.string(), {}, "store", "export on the machine that holds the store"});
  const store::Store st = store::Store::open(store_dir);
  const store::Episode ep = st.episode(e0.at("name").get<std::string>());
  const std::string serial = e0.at("camera");
  const store::CameraInfo& cam = ep.camera(serial);
  if (cam.wrist) throw Error("policies on a wrist camera cannot be exported yet", ErrorContext{store_dir.string(), {}, "camera", {}});
  const perception::TrackSet tracks = perception::read_tracks(perception::track_file_path(ep.dir(), ds.at("tracks")));
  const int64_t T = ep.num_frames();
  const double span_ms = static_cast<double>(ep.timestamp_ms(T - 1) - ep.timestamp_ms(0));
  const double control_hz = T > 1 && span_ms > 0 ? (T - 1) * 1000.0 / span_ms : 10.0;

  // The safety box: every TCP position the demonstrations visited, plus a margin.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = Eigen::Vector3d::Constant(-1e9);
  for (const auto& e : episodes) {
    const npy::MappedArray actions(ds_dir / "episodes" / e.at("name").get<std::string>() / "actions.npy");
    for (int64_t t = 0; t < actions.shape()[0]; ++t)
      for (int k = 0; k < 3; ++k) {
        const double v = actions.at(t * actions.shape()[1] + k);
        lo[k] = std::min(lo[k], v);
        hi[k] = std::max(hi[k], v);
      }
  }
  // How long the demonstrations' robot phases ran: deploy's default trial time limit.
  double demo_robot_s_max = 0;
  for (const auto& e : episodes)
    demo_robot_s_max = std::max(demo_robot_s_max, static_cast<double>(e.at("frames").get<int64_t>() -
                                                                      e.value("robot_start_index", int64_t{0})) / control_hz);
  lo.array() -= o.workspace_margin_m;
  hi.array() += o.workspace_margin_m;

  // Load through the architecture first: a bundle is only written from weights that fit it.
  std::unique_ptr<Policy> model = make_policy(config);
  const safetensors::File weight_file = safetensors::File::read(weights);
  nn::load_safetensors(*model, weight_file, weights.string(), true);
  // The steps behind these weights: the run's length, or a checkpoint's step (export --checkpoint).
  nlohmann::json trained_steps = run.at("train").at("steps");
  if (const auto it = weight_file.metadata().find("steps"); it != weight_file.metadata().end()) {
    try {
      trained_steps = std::stoll(it->second);
    } catch (const std::exception&) {
      throw Error("the weights' 'steps' metadata is not a number: '" + it->second + "'", ErrorContext{weights.string(), {}, "steps", "re-train or re-export the run"});
    }
  }
  StagedDirectory staged(o.out);
  nn::save_safetensors(*model, staged.path() / "model.safetensors", {{"format", "histpol-bundle-weights"}, {"policy", config.policy}});
  const std::string bytes = read_file(staged.path() / "model.safetensors");
  const dataset::Normalization norm = dataset::Normalization::from_json(ds.at("normalization"));
  nlohmann::json tracker = tracks.tracker;
  tracker["objects"] = tracks.objects;
  nlohmann::json manifest = {
      {"format", "histpol-policy-bundle"},
      {"format_version", kBundleFormatVersion},
      {"policy", config.to_json()},
      {"normalization", norm.to_json()},
      {"horizon", config.horizon},
      {"control_hz", control_hz},
      {"action", "xyz (base frame, m) + rotation-6D (first two rows of R) + gripper width (m), normalised"},
      {"observation", {{"obs", config.obs}, {"image_size", {config.image_width, config.image_height}},
                       {"voxel_m", ds.value("voxel_m", 0.005)}, {"cloud_stride_px", ds.value("cloud_stride_px", 2)}}},
      {"camera", {{"serial", serial}, {"width", cam.width}, {"height", cam.height}, {"K", flat(cam.K)},
                  {"T_base_cam", flat(cam.T_base_cam)}, {"depth_scale", cam.depth_scale}}},
      {"workspace", {{"min", {lo[0], lo[1], lo[2]}}, {"max", {hi[0], hi[1], hi[2]}}, {"margin_m", o.workspace_margin_m}}},
      {"task", e0.value("task", "")},
      {"demonstrations", {{"episodes", episodes.size()}, {"robot_phase_s_max", demo_robot_s_max}}},
      {"tracker", tracker},
      {"provenance", {{"run", fs::absolute(o.run).string()}, {"dataset", ds_dir.string()}, {"store", store_dir.string()},
                      {"steps", run.at("train").at("steps")},
                      {"trained_steps", trained_steps}}},
      {"files", {{"model.safetensors", {{"bytes", bytes.size()}, {"crc32", crc32_of(bytes)}}}}},
  };
  if (config.wrist_camera) {
    // The second image's camera: it rides on the TCP, so its pose is the hand-eye transform.
    const std::string wrist_serial = e0.at("wrist_camera");
    const store::CameraInfo& wrist = ep.camera(wrist_serial);
    manifest["wrist_camera"] = {{"serial", wrist_serial}, {"width", wrist.width}, {"height", wrist.height}, {"K", flat(wrist.K)},
                                {"T_tcp_cam", flat(wrist.T_tcp_cam)}};
  }
  write_file_atomic(staged.path() / "bundle.json", manifest.dump(2) + "\n");
  staged.commit();
  return {model->num_parameters(), bytes.size(), config.policy};
}

Bundle load_bundle(const fs::path& dir) {
  const fs::path manifest_path = dir / "bundle.json";
  const std::string hint = "re-export it with histpol export RUN --out BUNDLE";
  Bundle b;
  b.manifest = parse_json_file(manifest_path, hint);
  const nlohmann::json& m = b.manifest;
  const std::string where = manifest_path.string();
  try {
    if (m.value("format", "") != "histpol-policy-bundle")
      throw Error("not a histpol policy bundle", ErrorContext{where, {}, "format", hint});
    if (m.value("format_version", -1) != kBundleFormatVersion)
      throw Error("bundle format version " + m.value("format_version", nlohmann::json(-1)).dump() + " is not " +
                      std::to_string(kBundleFormatVersion) + ", the one this histpol reads",
                  ErrorContext{where, {}, "format_version", hint});
    const fs::path weights = dir / "model.safetensors";
    const auto& file = m.at("files").at("model.safetensors");
    if (!fs::exists(weights)) throw Error("bundle lacks its weights", ErrorContext{weights.string(), {}, {}, hint});
    // Read once: the CRC-32 check and the weights come from the same bytes.
    const std::string text = read_file(weights);
    std::vector<uint8_t> bytes(text.begin(), text.end());
    if (bytes.size() != file.at("bytes").get<uint64_t>())
      throw Error("weights are " + std::to_string(bytes.size()) + " bytes, the manifest says " + file.at("bytes").dump() + " (truncated?)",
                  ErrorContext{weights.string(), {}, "bytes", hint});
    if (crc32_of(text) != file.at("crc32").get<uint32_t>())
      throw Error("weights fail their CRC-32 check (corrupt)", ErrorContext{weights.string(), {}, "crc32", hint});
    b.config = PolicyConfig::from_json(m.at("policy"), where);
    b.normalization = dataset::Normalization::from_json(m.at("normalization"));
    b.control_hz = m.at("control_hz");
    if (!(b.control_hz > 0)) throw Error("control_hz must be > 0", ErrorContext{where, {}, "control_hz", hint});
    const auto& obs = m.at("observation");
    b.obs = obs.at("obs");
    b.voxel_m = obs.at("voxel_m");
    b.cloud_stride_px = obs.at("cloud_stride_px");
    const auto& cam = m.at("camera");
    b.camera = camera_from(cam, where, "camera");
    b.camera.T_base_cam = matrix_from<4, 4>(cam.at("T_base_cam"), where, "camera.T_base_cam");
    b.camera.depth_scale = cam.at("depth_scale");
    if (b.config.wrist_camera) {
      if (!m.contains("wrist_camera"))
        throw Error("the policy reads a wrist image but the manifest names no wrist camera", ErrorContext{where, {}, "wrist_camera", hint});
      const auto& wrist = m.at("wrist_camera");
      b.wrist_camera = camera_from(wrist, where, "wrist_camera");
      b.wrist_camera.T_tcp_cam = matrix_from<4, 4>(wrist.at("T_tcp_cam"), where, "wrist_camera.T_tcp_cam");
    }
    b.workspace_min = matrix_from<3, 1>(m.at("workspace").at("min"), where, "workspace.min");
    b.workspace_max = matrix_from<3, 1>(m.at("workspace").at("max"), where, "workspace.max");
    if ((b.workspace_min.array() >= b.workspace_max.array()).any())
      throw Error("workspace.min must be below workspace.max", ErrorContext{where, {}, "workspace", hint});
    b.task = m.value("task", "");
    if (m.contains("demonstrations")) {
      b.demo_robot_s_max = m.at("demonstrations").at("robot_phase_s_max");
      if (!(b.demo_robot_s_max >= 0))
        throw Error("demonstrations.robot_phase_s_max must be >= 0", ErrorContext{where, {}, "demonstrations", hint});
    }
    const auto& tracker = m.at("tracker");
    b.objects = tracker.at("objects").get<std::vector<std::string>>();
    b.tracker = perception::tracker_options_from_json(tracker);
    b.sampling = perception::sampling_options_from_json(tracker);
    b.oracle_tracks = tracker.value("oracle", false);
    if (b.config.uses_tracks() && (static_cast<int>(b.objects.size()) != b.config.num_objects ||
                                   b.sampling.points_per_object != b.config.points_per_object))
      throw Error("the tracker settings disagree with the policy's track shape", ErrorContext{where, {}, "tracker", hint});
    b.model = make_policy(b.config);
    nn::load_safetensors(*b.model, safetensors::File::parse(std::move(bytes), {}, weights.string()), weights.string(), true);
    b.model->eval();
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("malformed bundle manifest: ") + e.what(), ErrorContext{where, {}, {}, hint});
  }
  return b;
}

void override_lag_fill(Bundle& bundle, const std::string& lag_fill, const std::string& where) {
  if (lag_fill.empty()) return;
  bundle.config.track.lag_fill = lag_fill;
  bundle.config.validate(where);
}

void override_act_latent(Bundle& bundle, const std::string& act_latent, const std::string& where) {
  if (act_latent.empty()) return;
  if (bundle.config.act_latent_dim == 0)
    throw Error("this bundle's policy has no CVAE latent (act_latent_dim 0), so " + where + " does not apply",
                ErrorContext{where, {}, "act_latent_dim", "drop " + where + ", or train with \"policy\": {\"act_latent_dim\": 32}"});
  bundle.config.act_latent_inference = act_latent;
  bundle.config.validate(where);
  bundle.model->set_act_latent_inference(act_latent);  // the model holds its own copy of the config
}

}  // namespace histpol::policy
