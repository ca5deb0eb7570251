// Reading and writing histpol's episode store.
//
// Readers are lazy: opening an episode parses episode.json and memory-maps the per-frame arrays;
// images are decoded only when asked for. Writers stage each episode under a hidden directory and
// publish it with one rename, so a killed ingest never leaves a half-written episode visible.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "formats/npy/npy_mmap.hpp"
#include "formats/store/store_types.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/pose.hpp"

namespace histpol::store {

class Episode {
 public:
  explicit Episode(std::filesystem::path dir);

  const EpisodeMeta& meta() const { return meta_; }
  const std::filesystem::path& dir() const { return dir_; }
  int64_t num_frames() const { return meta_.num_frames; }

  int64_t timestamp_ms(int64_t i) const;
  Pose7 tcp_pose(int64_t i) const;
  double gripper_width_m(int64_t i) const;
  bool has_gripper_command() const { return gripper_command_.has_value(); }
  // The width commanded at frame i (meta().gripper_command); without one, the measured width.
  double gripper_command_m(int64_t i) const;
  std::vector<double> joints(int64_t i) const;  // empty when the episode has none

  const CameraInfo& camera(const std::string& serial) const;
  Eigen::Matrix4d T_base_cam(const std::string& serial, int64_t i) const;  // wrist cameras move
  std::filesystem::path color_path(const std::string& serial, int64_t i) const;
  std::filesystem::path depth_path(const std::string& serial, int64_t i) const;
  cv::Mat color(const std::string& serial, int64_t i) const;  // CV_8UC3, BGR
  cv::Mat depth(const std::string& serial, int64_t i) const;  // CV_16UC1; metres = value / depth_scale

 private:
  void check_index(int64_t i) const;
  std::filesystem::path dir_;
  EpisodeMeta meta_;
  npy::MappedArray timestamps_;
  npy::MappedArray tcp_;
  npy::MappedArray gripper_;
  std::optional<npy::MappedArray> joints_;
  std::optional<npy::MappedArray> gripper_command_;
};

class Store {
 public:
  static Store open(const std::filesystem::path& root);  // throws if no valid manifest
  const std::filesystem::path& root() const { return root_; }
  const Manifest& manifest() const { return manifest_; }
  // Committed episodes, sorted by name; staging directories are never listed.
  std::vector<std::string> episode_names() const;
  Episode episode(const std::string& name) const;
  std::filesystem::path episode_dir(const std::string& name) const;

 private:
  std::filesystem::path root_;
  Manifest manifest_;
};

// Creates ROOT and its manifest, or checks that an existing store is compatible (same schema
// and source format); cameras of new calibrations are appended to the manifest.
void ensure_store(const std::filesystem::path& root, const Manifest& manifest);
bool episode_exists(const std::filesystem::path& root, const std::string& name);

// Streams one episode into a staging directory; commit() publishes it.
class EpisodeWriter {
 public:
  EpisodeWriter(const std::filesystem::path& root, const std::string& name,
                const std::vector<std::string>& serials);

  // Frame files may be written from several threads, each for different indices.
  void write_color_png(const std::string& serial, int64_t i, std::span<const uint8_t> png);
  void write_depth_png(const std::string& serial, int64_t i, std::span<const uint8_t> png);
  void write_color(const std::string& serial, int64_t i, const cv::Mat& bgr);
  void write_depth(const std::string& serial, int64_t i, const cv::Mat& depth_u16);

  // Per-frame arrays, written once at commit. joints may be empty (then no joints.npy), and so
  // may gripper_command_m (then no gripper_command_m.npy).
  void commit(EpisodeMeta meta, const std::vector<int64_t>& timestamp_ms, const std::vector<Pose7>& tcp_pose,
              const std::vector<double>& gripper_width_m, const std::vector<std::vector<double>>& joints,
              const std::map<std::string, std::vector<int64_t>>& camera_timestamp_ms,
              const std::vector<double>& gripper_command_m = {});

  const std::filesystem::path& staging_path() const { return staged_.path(); }

 private:
  void write_bytes(const std::filesystem::path& path, std::span<const uint8_t> bytes);
  StagedDirectory staged_;
};

}  // namespace histpol::store
