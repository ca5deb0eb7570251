// Episode statistics and contact-sheet rendering with OpenCV drawing primitives.
#include "formats/store/store_inspect.hpp"

#include <algorithm>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"

namespace histpol::store {

EpisodeStats episode_stats(const Episode& ep) {
  EpisodeStats s;
  const auto& m = ep.meta();
  s.name = m.name;
  s.task = m.task;
  s.success = m.success;
  s.frames = ep.num_frames();
  s.preloaded_frames = m.robot_start_index;
  for (const auto& [reason, n] : m.dropped_frames) s.dropped_frames += n;
  for (const auto& c : m.cameras) s.cameras.push_back(c.serial);
  if (s.frames > 1) {
    s.duration_s = (ep.timestamp_ms(s.frames - 1) - ep.timestamp_ms(0)) / 1000.0;
    s.fps = s.duration_s > 0 ? (s.frames - 1) / s.duration_s : 0;
    for (int64_t i = 1; i < s.frames; ++i)
      s.max_frame_interval_ms = std::max(s.max_frame_interval_ms, ep.timestamp_ms(i) - ep.timestamp_ms(i - 1));
  }
  for (const auto& c : m.cameras) {
    npy::MappedArray cam_ts(ep.dir() / camera_dir(c.serial) / kTimestampFile);
    for (int64_t i = 0; i < s.frames && i < cam_ts.shape()[0]; ++i)
      s.max_sync_gap_ms = std::max<int64_t>(s.max_sync_gap_ms, std::llabs(static_cast<long long>(cam_ts.at(i)) - ep.timestamp_ms(i)));
  }
  return s;
}

namespace {

cv::Mat colorize_depth(const cv::Mat& depth_u16) {
  cv::Mat valid = depth_u16 > 0;
  double lo = 0, hi = 0;
  cv::minMaxLoc(depth_u16, &lo, &hi, nullptr, nullptr, valid);
  if (hi <= lo) hi = lo + 1;
  cv::Mat scaled;
  // Near is warm: invert so the closest surface maps to the top of the colour map.
  depth_u16.convertTo(scaled, CV_8U, -255.0 / (hi - lo), 255.0 * hi / (hi - lo));
  cv::Mat color;
  cv::applyColorMap(scaled, color, cv::COLORMAP_TURBO);
  color.setTo(cv::Scalar(0, 0, 0), ~valid);
  return color;
}

void put_label(cv::Mat& img, const std::string& text, cv::Point at, double scale = 0.45) {
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

cv::Mat plot_traces(const Episode& ep, int width, int height, const std::vector<int64_t>& marks) {
  cv::Mat plot(height, width, CV_8UC3, cv::Scalar(250, 250, 250));
  const int64_t n = ep.num_frames();
  const int left = 50, right = 10, top = 20, bottom = 25;
  const int w = width - left - right, h = height - top - bottom;
  // TCP x, y, z, the measured finger gap, and the commanded one when the episode has it: while
  // holding, the command sits below the gap, which stops on the object.
  const bool commands = ep.has_gripper_command();
  std::vector<std::vector<double>> series(commands ? 5 : 4);
  for (int64_t i = 0; i < n; ++i) {
    const Pose7 p = ep.tcp_pose(i);
    for (int k = 0; k < 3; ++k) series[static_cast<size_t>(k)].push_back(p[k]);
    series[3].push_back(ep.gripper_width_m(i));
    if (commands) series[4].push_back(ep.gripper_command_m(i));
  }
  // The TCP on the left axis; the gripper on its own, 0 to its widest (at least 100 mm), so a
  // command 10 mm below the measured gap stays visible beside metres of travel.
  double lo = 1e9, hi = -1e9, grip_hi = 0.1;
  for (size_t k = 0; k < series.size(); ++k)
    for (double v : series[k]) {
      if (k < 3) lo = std::min(lo, v), hi = std::max(hi, v);
      else grip_hi = std::max(grip_hi, v);
    }
  if (hi - lo < 1e-6) hi = lo + 1e-3;
  const double t0 = static_cast<double>(ep.timestamp_ms(0));
  const double t1 = std::max(t0 + 1, static_cast<double>(ep.timestamp_ms(n - 1)));
  auto px = [&](int64_t i) { return left + static_cast<int>((ep.timestamp_ms(i) - t0) / (t1 - t0) * w); };
  auto py = [&](size_t k, double v) {
    return k < 3 ? top + static_cast<int>((hi - v) / (hi - lo) * h) : top + static_cast<int>((grip_hi - v) / grip_hi * h);
  };
  cv::rectangle(plot, {left, top}, {left + w, top + h}, cv::Scalar(180, 180, 180));
  if (ep.meta().robot_start_index > 0 && ep.meta().robot_start_index < n)
    cv::rectangle(plot, {left, top}, {px(ep.meta().robot_start_index), top + h}, cv::Scalar(225, 235, 245), cv::FILLED);
  for (int64_t m : marks) cv::line(plot, {px(m), top}, {px(m), top + h}, cv::Scalar(200, 200, 200));
  const char* names[5] = {"tcp x", "tcp y", "tcp z", "gripper", "command"};
  for (size_t k = 0; k < series.size(); ++k) {
    for (int64_t i = 1; i < n; ++i)
      cv::line(plot, {px(i - 1), py(k, series[k][static_cast<size_t>(i - 1)])}, {px(i), py(k, series[k][static_cast<size_t>(i)])},
               kTraceColors[k], k == 3 ? 2 : 1, cv::LINE_AA);
    cv::putText(plot, names[k], {left + 10 + static_cast<int>(k) * 90, top - 6}, cv::FONT_HERSHEY_SIMPLEX, 0.45, kTraceColors[k], 1, cv::LINE_AA);
  }
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3f m", hi);  // the TCP's axis
  cv::putText(plot, buf, {2, top + 10}, cv::FONT_HERSHEY_SIMPLEX, 0.35, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  std::snprintf(buf, sizeof buf, "%.3f m", lo);
  cv::putText(plot, buf, {2, top + h}, cv::FONT_HERSHEY_SIMPLEX, 0.35, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  std::snprintf(buf, sizeof buf, "gripper 0 - %.0f mm", 1000.0 * grip_hi);
  cv::putText(plot, buf, {left + w - 150, top - 6}, cv::FONT_HERSHEY_SIMPLEX, 0.4, kTraceColors[3], 1, cv::LINE_AA);
  std::snprintf(buf, sizeof buf, "0 s  ...  %.1f s", (t1 - t0) / 1000.0);
  cv::putText(plot, buf, {left, height - 7}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  return plot;
}

}  // namespace

void write_contact_sheet(const Episode& ep, const std::filesystem::path& out, const ContactSheetOptions& opt) {
  const auto& cams = ep.meta().cameras;
  if (cams.empty() || ep.num_frames() == 0) throw Error("episode has no frames to show", in_file(ep.dir().string()));
  const CameraInfo& cam = opt.camera.empty() ? cams.front() : ep.camera(opt.camera);
  const int64_t n = ep.num_frames();
  const int columns = static_cast<int>(std::min<int64_t>(opt.columns, n));
  const int tw = opt.tile_width, th = tw * cam.height / std::max(1, cam.width);
  std::vector<int64_t> picks;
  for (int c = 0; c < columns; ++c) picks.push_back(columns == 1 ? 0 : c * (n - 1) / (columns - 1));
  const int header = 28;
  cv::Mat sheet(header + 2 * th + kTracePlotHeight, columns * tw, CV_8UC3, cv::Scalar(250, 250, 250));
  char title[256];
  std::snprintf(title, sizeof title, "%s  task: %s  camera %s  %lld frames (%lld pre-loaded)", ep.meta().name.c_str(),
                ep.meta().task.c_str(), cam.serial.c_str(), static_cast<long long>(n),
                static_cast<long long>(ep.meta().robot_start_index));
  cv::putText(sheet, title, {6, 19}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(30, 30, 30), 1, cv::LINE_AA);
  for (int c = 0; c < columns; ++c) {
    const int64_t i = picks[static_cast<size_t>(c)];
    cv::Mat color, depth;
    cv::resize(ep.color(cam.serial, i), color, {tw, th}, 0, 0, cv::INTER_AREA);
    cv::resize(colorize_depth(ep.depth(cam.serial, i)), depth, {tw, th}, 0, 0, cv::INTER_NEAREST);
    char label[64];
    std::snprintf(label, sizeof label, "#%lld  %.2f s", static_cast<long long>(i), (ep.timestamp_ms(i) - ep.timestamp_ms(0)) / 1000.0);
    put_label(color, label, {5, 16});
    color.copyTo(sheet(cv::Rect(c * tw, header, tw, th)));
    depth.copyTo(sheet(cv::Rect(c * tw, header + th, tw, th)));
  }
  plot_traces(ep, columns * tw, kTracePlotHeight, picks)
      .copyTo(sheet(cv::Rect(0, header + 2 * th, columns * tw, kTracePlotHeight)));
  std::vector<uint8_t> png;
  cv::imencode(".png", sheet, png);
  write_file_atomic(out, std::span<const uint8_t>(png));
}

}  // namespace histpol::store
