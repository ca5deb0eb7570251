// Deterministic synthetic RISE episodes: textured colour, a tilted-plane depth, a smooth TCP path.
#include "tests/formats/ingest/rise_fixture.hpp"

#include <cmath>

namespace histpol::test {
namespace fs = std::filesystem;

Eigen::Matrix3d RiseFixture::K() const {
  Eigen::Matrix3d k;
  k << 0.9 * width, 0, width / 2.0 - 0.5, 0, 0.9 * width, height / 2.0 - 0.5, 0, 0, 1;
  return k;
}

Eigen::Matrix4d RiseFixture::T_base_cam() const {
  Pose7 p;
  p << 1.1, 0.0, 0.55, 0.0, 0.0, 0.9239, 0.3827;  // looking down-and-back at the table
  return pose7_to_matrix(p);
}

Pose7 RiseFixture::tcp(int i) const {
  const double s = frames > 1 ? static_cast<double>(i) / (frames - 1) : 0;
  Pose7 p;
  const double a = 0.3 * s;
  p << 0.5 + 0.1 * s, 0.05 * std::sin(3 * s), 0.2 - 0.1 * s, std::cos(a / 2) * 0.0, std::sin(a / 2), std::cos(a / 2), 0.0;
  p.tail<4>().normalize();
  return p;
}

double RiseFixture::gripper_width_m(int i) const { return i < frames / 2 ? 0.08 : 0.02; }
double RiseFixture::gripper_command_m(int i) const { return i < frames / 2 ? 0.08 : 0.005; }  // closed on a 2 cm object

cv::Mat RiseFixture::color(int i) const {
  cv::Mat img(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>((x * 7 + i * 3) & 255), static_cast<uint8_t>((y * 11) & 255),
                                          static_cast<uint8_t>(((x ^ y) * 5 + i) & 255));
  return img;
}

cv::Mat RiseFixture::depth_mm(int i) const {
  cv::Mat d(height, width, CV_16UC1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) d.at<uint16_t>(y, x) = static_cast<uint16_t>(700 + 2 * y + x + i);
  d.at<uint16_t>(0, 0) = 0;  // a hole, as real sensors have
  return d;
}

void RiseFixture::write_calibration(const fs::path& root) const {
  Pose7 calib_tcp;
  calib_tcp << 0.5, 0.0, 0.17, 0.0, 0.0, 1.0, 0.0;
  rise::write_calibration(root, rise::make_calibration(calib_id, {{serial, K()}}, {{serial, T_base_cam()}}, calib_tcp));
}

void RiseFixture::write_episode(const fs::path& root, const std::string& name, std::optional<int64_t> robot_start_ms) const {
  rise::EpisodeWriter writer(episode_dir(root, name), calib_id);
  for (int i = 0; i < frames; ++i) {
    writer.write_camera_frame(serial, timestamp(i), color(i), depth_mm(i));
    writer.write_lowdim(timestamp(i), tcp(i), gripper_width_m(i), gripper_command_m(i));
  }
  rise::EpisodeMetadata meta;
  meta.finish_time_ms = timestamp(frames - 1);
  meta.rating = rating;
  meta.task = "fixture_task";
  meta.robot_start_time_ms = robot_start_ms;
  writer.finish(meta);
}

}  // namespace histpol::test
