// Builds a track dataset from a tracked store: decodes every frame once into the cache.
#include <algorithm>
#include <chrono>
#include <opencv2/imgproc.hpp>

#include "formats/npy/npy.hpp"
#include "formats/store/store.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/base/progress.hpp"
#include "libcore/dataset/dataset.hpp"
#include "libcore/dataset/image_warp.hpp"
#include "libcore/dataset/observation.hpp"
#include "libcore/dataset/rotation6d.hpp"
#include "libcore/geometry/camera.hpp"
#include "libcore/perception/track_file.hpp"

namespace histpol::dataset {
namespace fs = std::filesystem;

namespace {

// The serial of the episode's one wrist camera; an episode without one cannot give the image.
std::string wrist_camera_serial(const store::Episode& ep) {
  std::string serial;
  for (const store::CameraInfo& c : ep.meta().cameras)
    if (c.wrist) {
      if (!serial.empty())
        throw Error("the episode has two wrist cameras (" + serial + ", " + c.serial + "); --wrist-camera takes one",
                    ErrorContext{ep.dir().string(), {}, "cameras", {}});
      serial = c.serial;
    }
  if (serial.empty())
    throw Error("the episode has no wrist camera, which --wrist-camera needs", ErrorContext{ep.dir().string(), {}, "cameras",
                "record with a wrist camera (histpol sim record --wrist) or drop --wrist-camera"});
  return serial;
}

}  // namespace

DatasetSummary build_dataset(const DatasetOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  if (o.obs != "image" && o.obs != "cloud") throw Error("--obs must be image or cloud", ErrorContext{"", {}, "obs", {}});
  if (o.wrist_camera && o.obs != "image")
    throw Error("--wrist-camera adds a second image observation; point-cloud datasets (--obs cloud) take the global camera only",
                ErrorContext{"", {}, "wrist_camera", "drop --wrist-camera or build an image dataset"});
  if (o.horizon < 1 || o.drop_max < 0 || o.val_frac < 0 || o.val_frac >= 1)
    throw Error("invalid dataset options (horizon >= 1, drop_max >= 0, 0 <= val_frac < 1)");
  const store::Store st = store::Store::open(o.store);
  std::vector<std::string> names = st.episode_names();
  if (names.empty()) throw Error("store holds no episodes", in_file(o.store.string()));
  std::vector<std::string> skipped;
  if (o.successful_only) {
    std::vector<std::string> kept;
    for (const auto& n : names) (st.episode(n).meta().success ? kept : skipped).push_back(n);
    if (kept.empty())
      throw Error("every episode of the store is marked unsuccessful, so --successful-only leaves none",
                  ErrorContext{o.store.string(), {}, "successful_only", "drop --successful-only, or record or ingest successful episodes"});
    names = std::move(kept);
  }
  // Deterministic split by a seeded shuffle of the sorted names.
  std::vector<std::string> order = names;
  std::mt19937_64 rng(o.seed);
  std::shuffle(order.begin(), order.end(), rng);
  const size_t n_val = names.size() > 1 ? std::max<size_t>(o.val_frac > 0 ? 1 : 0, static_cast<size_t>(o.val_frac * names.size())) : 0;
  std::vector<std::string> val(order.begin(), order.begin() + static_cast<long>(n_val));

  int64_t total = 0;
  for (const auto& n : names) total += st.episode(n).num_frames();
  ProgressBar progress("dataset", total, "frames", o.progress);
  fs::create_directories(o.out / "episodes");
  StagedDirectory::remove_stale(o.out / "episodes");
  nlohmann::json config = {{"format", "histpol-track-dataset"}, {"format_version", 1}, {"store", fs::absolute(o.store).string()},
                           {"obs", o.obs}, {"image_size", {o.image_width, o.image_height}}, {"voxel_m", o.voxel_m},
                           {"horizon", o.horizon}, {"drop_max", o.drop_max}, {"val_frac", o.val_frac}, {"seed", o.seed},
                           {"tracks", o.tracks}, {"normalization", o.normalization.to_json()}, {"wrist_camera", o.wrist_camera},
                           {"action", kActionDescription}, {"successful_only", o.successful_only},
                           {"skipped_unsuccessful", skipped}};
  Eigen::Vector3d tcp_min = Eigen::Vector3d::Constant(1e9), tcp_max = Eigen::Vector3d::Constant(-1e9);
  DatasetSummary summary;
  for (const auto& name : names) {
    const store::Episode ep = st.episode(name);
    const std::string wrist_serial = o.wrist_camera ? wrist_camera_serial(ep) : std::string();  // before the slow reads
    const perception::TrackSet tracks = perception::read_tracks(perception::track_file_path(ep.dir(), o.tracks));
    const std::string serial = o.camera.empty() ? tracks.camera : o.camera;
    const store::CameraInfo& cam = ep.camera(serial);
    if (!wrist_serial.empty() && wrist_serial == serial)
      throw Error("the main camera is the wrist camera; --wrist-camera adds the wrist camera beside a fixed one",
                  ErrorContext{ep.dir().string(), {}, "camera", "track and observe in the global camera"});
    const int64_t T = ep.num_frames();
    if (tracks.frames != T) throw Error("tracks and episode disagree in length", ErrorContext{ep.dir().string(), {}, "tracks", "re-run histpol track"});
    StagedDirectory staged(o.out / "episodes" / name);
    std::vector<float> actions;
    for (int64_t t = 0; t < T; ++t) {
      const auto a = pose_to_action(pose7_to_matrix(ep.tcp_pose(t)), ep.gripper_width_m(t));
      for (int k = 0; k < kActionDim; ++k) actions.push_back(static_cast<float>(a[k]));
      tcp_min = tcp_min.cwiseMin(Eigen::Vector3d(a[0], a[1], a[2]));
      tcp_max = tcp_max.cwiseMax(Eigen::Vector3d(a[0], a[1], a[2]));
    }
    npy::write<float>(staged.path() / "actions.npy", {T, kActionDim}, actions);
    if (ep.has_gripper_command()) {
      std::vector<float> command;
      for (int64_t t = 0; t < T; ++t) command.push_back(static_cast<float>(ep.gripper_command_m(t)));
      npy::write<float>(staged.path() / "gripper_command.npy", {T}, command);
    }
    npy::write<float>(staged.path() / "tracks.npy", {tracks.num_objects(), tracks.points_per_object, T, 3}, tracks.points);
    npy::write<uint8_t>(staged.path() / "visible.npy", {tracks.num_objects(), tracks.points_per_object, T}, tracks.visible);
    std::vector<uint8_t> images, wrist_images;
    std::vector<float> cloud;
    std::vector<int64_t> offsets = {0};
    for (int64_t t = 0; t < T; ++t) {
      const cv::Mat color = ep.color(serial, t);
      if (o.obs == "image") {
        const cv::Mat small = image_observation(color, o.image_width, o.image_height);
        images.insert(images.end(), small.data, small.data + small.total() * 3);
        if (!wrist_serial.empty()) {
          const cv::Mat wrist = image_observation(ep.color(wrist_serial, t), o.image_width, o.image_height);
          wrist_images.insert(wrist_images.end(), wrist.data, wrist.data + wrist.total() * 3);
        }
      } else {
        const auto pinhole = geometry::PinholeCamera::from_K(cam.K, cam.width, cam.height);
        const std::vector<float> frame_cloud = cloud_observation(color, ep.depth(serial, t), pinhole, cam.depth_scale,
                                                                 ep.T_base_cam(serial, t), o.normalization, o.voxel_m, o.cloud_stride_px);
        cloud.insert(cloud.end(), frame_cloud.begin(), frame_cloud.end());
        offsets.push_back(static_cast<int64_t>(cloud.size() / 6));
      }
      progress.add(1);
    }
    if (o.obs == "image") npy::write<uint8_t>(staged.path() / "obs_image.npy", {T, o.image_height, o.image_width, 3}, images);
    if (!wrist_serial.empty())
      npy::write<uint8_t>(staged.path() / "obs_wrist_image.npy", {T, o.image_height, o.image_width, 3}, wrist_images);
    if (o.obs == "cloud") {
      npy::write<float>(staged.path() / "cloud.npy", {static_cast<int64_t>(cloud.size() / 6), 6}, cloud);
      npy::write<int64_t>(staged.path() / "cloud_offsets.npy", {T + 1}, offsets);
    }
    staged.commit();
    const bool is_val = std::find(val.begin(), val.end(), name) != val.end();
    const int64_t samples = std::max<int64_t>(0, T - 1 - ep.meta().robot_start_index);
    nlohmann::json entry = {{"name", name}, {"frames", T}, {"robot_start_index", ep.meta().robot_start_index},
                            {"split", is_val ? "val" : "train"}, {"objects", tracks.objects},
                            {"points_per_object", tracks.points_per_object}, {"camera", serial}, {"task", ep.meta().task}};
    if (!wrist_serial.empty()) entry["wrist_camera"] = wrist_serial;
    if (ep.has_gripper_command()) entry["gripper_command"] = true;
    // The SE(3) augmentation's image warp (train.se3_warp_image) needs the camera at the cached
    // size. A wrist camera moves with the TCP, so no plane homography describes its view.
    if (o.obs == "image" && !cam.wrist) {
      store::CameraInfo cached = cam;
      cached.K = intrinsics_for_resized_image(cam.K, cam.width, cam.height, o.image_width, o.image_height);
      cached.width = o.image_width, cached.height = o.image_height;
      entry["image_camera"] = store::to_json(cached);
    }
    config["episodes"].push_back(std::move(entry));
    (is_val ? summary.episodes_val : summary.episodes_train)++;
    (is_val ? summary.samples_val : summary.samples_train) += samples;
    summary.frames += T;
  }
  progress.finish();
  if (o.fit_workspace_margin_m >= 0 && total > 0) {
    // Actions are stored raw and normalised at sampling time, so the box can be set after the
    // pass. The clouds were cropped to the fixed box (crop_min / crop_max), which stays.
    Normalization fitted = o.normalization;
    fitted.trans_min = tcp_min.array() - o.fit_workspace_margin_m;
    fitted.trans_max = tcp_max.array() + o.fit_workspace_margin_m;
    config["normalization"] = fitted.to_json();
    config["normalization"]["fitted_margin_m"] = o.fit_workspace_margin_m;
  }
  write_file_atomic(o.out / "dataset.json", config.dump(2) + "\n");
  summary.skipped_unsuccessful = skipped;
  summary.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace histpol::dataset
