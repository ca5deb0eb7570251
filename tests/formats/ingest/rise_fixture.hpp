// Builds small RISE-layout source folders for ingest tests through the real RISE writer, with
// knobs for each class of bad input.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "formats/rise/rise_layout.hpp"
#include "libcore/base/pose.hpp"

namespace histpol::test {

struct RiseFixture {
  int width = 64;
  int height = 48;
  int frames = 12;
  int rating = 8;  // metadata.json's; below 2 marks the episode unsuccessful
  int64_t t0_ms = 1700000000000;
  int64_t period_ms = 100;
  std::string serial = "750612070851";
  std::string calib_id = "1699999999999";

  // Known ground truth the tests compare against.
  Eigen::Matrix3d K() const;
  Eigen::Matrix4d T_base_cam() const;
  Pose7 tcp(int i) const;
  double gripper_width_m(int i) const;    // measured (gripper_info/)
  double gripper_command_m(int i) const;  // commanded (gripper_command/)
  cv::Mat color(int i) const;
  cv::Mat depth_mm(int i) const;

  void write_calibration(const std::filesystem::path& root) const;
  // Writes ROOT/train/<name>/ (calibration must exist or be written separately).
  void write_episode(const std::filesystem::path& root, const std::string& name,
                     std::optional<int64_t> robot_start_ms = {}) const;
  std::filesystem::path episode_dir(const std::filesystem::path& root, const std::string& name) const {
    return root / "train" / name;
  }
  int64_t timestamp(int i) const { return t0_ms + period_ms * i; }
};

}  // namespace histpol::test
