// Sampling from a track dataset: memory-mapped caches, random drop, SE(3) and image-shift augmentation.
#include <Eigen/Geometry>
#include <algorithm>
#include <cstring>
#include <opencv2/core.hpp>

#include "formats/store/store_types.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/dataset/dataset.hpp"
#include "libcore/dataset/image_warp.hpp"
#include "libcore/dataset/observation.hpp"
#include "libcore/dataset/rotation6d.hpp"

namespace histpol::dataset {
namespace fs = std::filesystem;

struct TrackDataset::Episode {
  std::string name;
  int64_t frames = 0, robot_start = 0;
  int N = 0, K = 0;
  npy::MappedArray actions, tracks, visible;
  std::optional<npy::MappedArray> images, wrist_images, cloud, cloud_offsets;
  std::optional<npy::MappedArray> gripper_command;  // F32 [T]; absent: the label is the measured width
  std::optional<ImageCamera> camera;  // image datasets with a fixed camera (for se3_warp_image)
  double plane_z = 0;                 // mean height of the tracked points at frame 0
  Episode(const fs::path& dir)
      : actions(dir / "actions.npy"), tracks(dir / "tracks.npy"), visible(dir / "visible.npy") {}
};

TrackDataset TrackDataset::open(const fs::path& dir) {
  TrackDataset d;
  d.dir_ = dir;
  try {
    d.config_ = nlohmann::json::parse(read_file(dir / "dataset.json"));
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("invalid dataset.json: ") + e.what(), in_file((dir / "dataset.json").string()));
  }
  if (d.config_.value("format", "") != "histpol-track-dataset")
    throw Error("not a histpol track dataset", ErrorContext{(dir / "dataset.json").string(), {}, "format", "build one with histpol dataset"});
  d.norm_ = Normalization::from_json(d.config_.at("normalization"));
  d.horizon_ = d.config_.at("horizon");
  d.drop_max_ = d.config_.at("drop_max");
  d.obs_ = d.config_.at("obs");
  for (const auto& e : d.config_.at("episodes")) {
    const fs::path ed = dir / "episodes" / e.at("name").get<std::string>();
    auto ep = std::make_shared<Episode>(ed);
    ep->name = e.at("name");
    ep->frames = e.at("frames");
    ep->robot_start = e.at("robot_start_index");
    const auto& ts = ep->tracks.shape();
    if (ts.size() != 4 || ts[2] != ep->frames || ep->actions.shape() != std::vector<int64_t>{ep->frames, kActionDim})
      throw Error("cached arrays disagree with dataset.json", ErrorContext{ed.string(), {}, {}, "rebuild the dataset"});
    const auto& tracks_h = ep->tracks.header();
    if (tracks_h.dtype.descr() != "<f4" || tracks_h.fortran_order || ep->visible.header().dtype.descr() != "|u1" ||
        ep->visible.shape() != std::vector<int64_t>{ts[0], ts[1], ts[2]})
      throw Error("tracks.npy must be <f4 C-order and visible.npy |u1 of the same [N, K, T]",
                  ErrorContext{ed.string(), {}, "tracks", "rebuild the dataset with histpol dataset"});
    ep->N = static_cast<int>(ts[0]);
    ep->K = static_cast<int>(ts[1]);
    if (e.contains("image_camera")) {
      const store::CameraInfo cam = store::camera_from_json(e.at("image_camera"), (dir / "dataset.json").string());
      ep->camera = ImageCamera{cam.K, cam.T_base_cam};
    }
    const float* xyz = reinterpret_cast<const float*>(ep->tracks.data());
    for (int64_t p = 0; p < ts[0] * ts[1]; ++p) ep->plane_z += xyz[p * ts[2] * 3 + 2] / static_cast<double>(ts[0] * ts[1]);
    if (d.obs_ == "image") ep->images.emplace(ed / "obs_image.npy");
    if (e.value("gripper_command", false)) {
      ep->gripper_command.emplace(ed / "gripper_command.npy");
      if (ep->gripper_command->shape() != std::vector<int64_t>{ep->frames} || ep->gripper_command->header().dtype.descr() != "<f4")
        throw Error("gripper_command.npy must be <f4 [frames]", ErrorContext{ed.string(), {}, "gripper_command", "rebuild the dataset"});
    }
    if (d.config_.value("wrist_camera", false)) {
      if (!ep->images)
        throw Error("wrist_camera is set in a dataset without images (obs '" + d.obs_ + "')",
                    ErrorContext{(dir / "dataset.json").string(), {}, "wrist_camera", "rebuild the dataset"});
      ep->wrist_images.emplace(ed / "obs_wrist_image.npy");
      if (ep->wrist_images->shape() != ep->images->shape())
        throw Error("obs_wrist_image.npy and obs_image.npy differ in shape", ErrorContext{ed.string(), {}, "obs_wrist_image", "rebuild the dataset"});
    }
    if (d.obs_ == "cloud") ep->cloud.emplace(ed / "cloud.npy"), ep->cloud_offsets.emplace(ed / "cloud_offsets.npy");
    const int index = static_cast<int>(d.episodes_.size());
    auto& list = e.at("split") == "val" ? d.val_ : d.train_;
    for (int64_t t = std::max<int64_t>(1, ep->robot_start); t + 1 < ep->frames; ++t) list.emplace_back(index, t);
    d.episodes_.push_back(std::move(ep));
  }
  return d;
}

int64_t TrackDataset::size(Split split) const {
  return static_cast<int64_t>((split == Split::kTrain ? train_ : val_).size());
}

const std::pair<int, int64_t>& TrackDataset::entry(Split split, int64_t index) const {
  const auto& list = split == Split::kTrain ? train_ : val_;
  if (index < 0 || index >= static_cast<int64_t>(list.size()))
    throw Error("sample index " + std::to_string(index) + " is outside the " + std::to_string(list.size()) + " " +
                    (split == Split::kTrain ? "train" : "val") + " samples",
                ErrorContext{dir_.string(), index, split == Split::kTrain ? "train" : "val", {}});
  return list[static_cast<size_t>(index)];
}

int64_t TrackDataset::frames_after_start(Split split, int64_t index) const {
  const auto& [e, t] = entry(split, index);
  return t - std::max<int64_t>(1, episodes_[static_cast<size_t>(e)]->robot_start);
}

Sample TrackDataset::sample(Split split, int64_t index, std::mt19937_64& rng, const AugmentOptions& aug) const {
  const auto& [e, t] = entry(split, index);
  int drop = aug.fixed_drop;
  std::optional<Eigen::Matrix4d> T_aug;
  if (split == Split::kTrain) {
    if (aug.random_drop && aug.fixed_drop == 0) {
      // At probability 1 no extra number is drawn, so the default stream is that of before.
      const bool drops = aug.drop_probability >= 1.0 || std::uniform_real_distribution<double>(0, 1)(rng) < aug.drop_probability;
      if (drops) drop = std::uniform_int_distribution<int>(0, drop_max_)(rng);
    }
    if (aug.se3) {
      std::uniform_real_distribution<double> u(-1, 1);
      const Eigen::Vector3d center = (norm_.trans_min + norm_.trans_max) / 2;
      Eigen::Matrix4d R = Eigen::Matrix4d::Identity();
      R.topLeftCorner<3, 3>() = Eigen::AngleAxisd(aug.max_yaw_rad * u(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix();
      Eigen::Matrix4d to_center = Eigen::Matrix4d::Identity(), back = Eigen::Matrix4d::Identity();
      to_center.topRightCorner<3, 1>() = -center;
      back.topRightCorner<3, 1>() = center + Eigen::Vector3d(aug.max_shift_m * u(rng), aug.max_shift_m * u(rng), 0);
      T_aug = back * R * to_center;  // rotate about the workspace centre, then shift
    }
  }
  const Episode& episode = *episodes_[static_cast<size_t>(e)];
  Sample s = make_sample(episode, t, drop, T_aug ? &*T_aug : nullptr);
  if (T_aug && aug.se3_warp_image && !s.image.empty()) {
    if (!episode.camera)
      throw Error("se3_warp_image needs the camera at the cached image size, which this dataset does not record",
                  ErrorContext{(dir_ / "dataset.json").string(), {}, "episodes[].image_camera",
                               "rebuild the dataset with this histpol dataset (datasets of wrist cameras cannot warp)"});
    s.image = warp_image_with_scene_shift(s.image, *episode.camera, *T_aug, episode.plane_z);
  }
  if (split == Split::kTrain && aug.image_shift_px > 0 && !s.image.empty()) {
    std::uniform_int_distribution<int> shift(-aug.image_shift_px, aug.image_shift_px);
    const int dx = shift(rng), dy = shift(rng);
    s.image = shift_image(s.image, dx, dy);
    // The wrist image gets its own shift (DrQ shifts every image independently). The SE(3)
    // transform moves the arm with the objects, so they keep their place in the view from the
    // hand; the table under them does not move, and no warp of this image could show that.
    if (!s.wrist_image.empty()) {
      const int wx = shift(rng), wy = shift(rng);
      s.wrist_image = shift_image(s.wrist_image, wx, wy);
    }
  }
  return s;
}

cv::Mat shift_image(const cv::Mat& image, int dx, int dy) {
  const int pad = std::max(std::abs(dx), std::abs(dy));
  if (pad == 0) return image;
  cv::Mat padded;
  cv::copyMakeBorder(image, padded, pad, pad, pad, pad, cv::BORDER_REPLICATE);
  // Content moves by (dx, dy): output pixel (x, y) shows input pixel (x - dx, y - dy).
  return padded(cv::Rect(pad - dx, pad - dy, image.cols, image.rows)).clone();
}

Sample TrackDataset::sample_at(const std::string& episode, int64_t frame, int drop) const {
  for (const auto& e : episodes_)
    if (e->name == episode) {
      if (frame < 1 || frame + 1 >= e->frames) throw Error("frame has no full sample", ErrorContext{episode, frame, {}, {}});
      return make_sample(*e, frame, drop, nullptr);
    }
  throw Error("no episode '" + episode + "' in the dataset", in_file(dir_.string()));
}

Sample TrackDataset::make_sample(const Episode& e, int64_t t, int drop, const Eigen::Matrix4d* T_aug) const {
  Sample s;
  s.episode = e.name;
  s.frame = t;
  s.num_objects = e.N;
  s.points_per_object = e.K;
  s.history = static_cast<int>(std::max<int64_t>(1, t - drop));
  s.drop = static_cast<int>(t - s.history);
  const Eigen::Matrix3d R_aug = T_aug ? Eigen::Matrix3d(T_aug->topLeftCorner<3, 3>()) : Eigen::Matrix3d::Identity();
  // Frame f's pose and width; `command_frame` >= 0 puts the gripper commanded there in its place.
  auto action_at = [&](int64_t f, int64_t command_frame, std::vector<float>& out) {
    double a[kActionDim];
    for (int k = 0; k < kActionDim; ++k) a[k] = e.actions.at(f * kActionDim + k);
    if (command_frame >= 0) a[kActionDim - 1] = e.gripper_command->at(command_frame);
    if (T_aug) {
      Eigen::Matrix<double, 6, 1> r6;
      for (int k = 0; k < 6; ++k) r6[k] = a[3 + k];
      const Eigen::Vector3d p = R_aug * Eigen::Vector3d(a[0], a[1], a[2]) + T_aug->topRightCorner<3, 1>();
      const auto r = rotation_to_6d(R_aug * rotation_from_6d(r6));
      for (int k = 0; k < 3; ++k) a[k] = p[k];
      for (int k = 0; k < 6; ++k) a[3 + k] = r[k];
    }
    norm_.normalize_action(a);
    for (double v : a) out.push_back(static_cast<float>(v));
  };
  action_at(t, -1, s.proprio);
  for (int h = 0; h < horizon_; ++h) {
    const int64_t f = std::min<int64_t>(t + 1 + h, e.frames - 1);
    action_at(f, e.gripper_command ? f - 1 : -1, s.actions);  // the command that drove frame f - 1 to f
  }
  // History: frames [0, L) of every track (relative tracks only rotate under augmentation).
  // Both arrays were written by build_dataset as F32 and U8 (checked in open()).
  const TrackHistoryView view{reinterpret_cast<const float*>(e.tracks.data()), e.visible.data(), e.N, e.K, e.frames};
  TrackFeatures features = track_features(view, s.history, norm_, T_aug ? *T_aug : Eigen::Matrix4d::Identity());
  s.tracks = std::move(features.displacement);
  s.track_visible = std::move(features.visible);
  s.track_position = std::move(features.last_position);
  if (e.images) {
    const auto& shape = e.images->shape();
    const int H = static_cast<int>(shape[1]), W = static_cast<int>(shape[2]);
    const uint8_t* src = e.images->data() + static_cast<size_t>(t) * H * W * 3;
    s.image = cv::Mat(H, W, CV_8UC3, const_cast<uint8_t*>(src)).clone();
    if (e.wrist_images) {
      const uint8_t* wrist = e.wrist_images->data() + static_cast<size_t>(t) * H * W * 3;
      s.wrist_image = cv::Mat(H, W, CV_8UC3, const_cast<uint8_t*>(wrist)).clone();
    }
  } else {
    const auto begin = static_cast<int64_t>(e.cloud_offsets->at(t)), end = static_cast<int64_t>(e.cloud_offsets->at(t + 1));
    for (int64_t r = begin; r < end; ++r) {
      Eigen::Vector3d X(e.cloud->at(r * 6), e.cloud->at(r * 6 + 1), e.cloud->at(r * 6 + 2));
      if (T_aug) X = R_aug * X + T_aug->topRightCorner<3, 1>();
      s.cloud.insert(s.cloud.end(), {static_cast<float>(X.x()), static_cast<float>(X.y()), static_cast<float>(X.z()),
                                     static_cast<float>(e.cloud->at(r * 6 + 3)), static_cast<float>(e.cloud->at(r * 6 + 4)),
                                     static_cast<float>(e.cloud->at(r * 6 + 5))});
    }
  }
  return s;
}

}  // namespace histpol::dataset
