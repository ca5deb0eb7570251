// Executes an EpisodePlan: copies or transcodes every frame into a staged store episode, in
// parallel over frames for PNG sources and streaming through videos for mp4 sources.
#include <atomic>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <thread>

#include "formats/image/png_check.hpp"
#include "formats/ingest/episode_plan.hpp"
#include "formats/store/store.hpp"
#include "libcore/base/error.hpp"
#include "libcore/base/progress.hpp"

namespace histpol::ingest {
namespace fs = std::filesystem;

namespace {

// PNG sources are validated structurally (signature, every chunk CRC, IEND, IHDR size and
// format) and copied byte for byte: lossless and an order of magnitude faster than re-encoding.
void copy_png_frame(const fs::path& src, const store::CameraInfo& cam, bool depth, int64_t frame,
                    store::EpisodeWriter& writer, int64_t index) {
  std::string bytes;
  try {
    bytes = read_file(src);
  } catch (const Error& e) {
    throw Error("missing frame file", ErrorContext{src.string(), frame, depth ? "depth" : "color", "re-export the recording"});
  }
  const std::span data(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
  image::PngInfo info;
  try {
    info = image::check_png(data, src.string());
  } catch (const Error& e) {
    throw Error(e.message(), ErrorContext{src.string(), frame, depth ? "depth" : "color", e.context().hint});
  }
  if (info.width != cam.width || info.height != cam.height)
    throw Error("frame size " + std::to_string(info.width) + "x" + std::to_string(info.height) + " differs from the camera's " +
                    std::to_string(cam.width) + "x" + std::to_string(cam.height),
                ErrorContext{src.string(), frame, depth ? "depth" : "color", {}});
  if (depth && (info.bit_depth != 16 || info.color_type != 0))
    throw Error("depth PNG must be 16-bit single channel", ErrorContext{src.string(), frame, "depth", "export raw depth, not a visualisation"});
  if (depth) {
    writer.write_depth_png(cam.serial, index, data);
  } else if (info.bit_depth == 8 && (info.color_type == 2 || info.color_type == 6 || info.color_type == 3)) {
    writer.write_color_png(cam.serial, index, data);
  } else {
    // Unusual colour PNGs (gray, 16-bit) are normalised to 8-bit BGR.
    writer.write_color(cam.serial, index, image::decode_png(data, src.string(), false));
  }
}

void write_png_frames(const EpisodePlan& plan, const IngestOptions& options, store::EpisodeWriter& writer,
                      ProgressBar* progress) {
  const auto n = static_cast<int64_t>(plan.timestamp_ms.size());
  std::atomic<int64_t> next{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto worker = [&] {
    for (int64_t i; (i = next++) < n;) {
      try {
        for (const CameraPlan& cam : plan.cameras) {
          copy_png_frame(cam.color_files[static_cast<size_t>(i)], cam.info, false, cam.timestamp_ms[static_cast<size_t>(i)], writer, i);
          copy_png_frame(cam.depth_files[static_cast<size_t>(i)], cam.info, true, cam.timestamp_ms[static_cast<size_t>(i)], writer, i);
        }
        if (progress) progress->add(1);
      } catch (...) {
        std::lock_guard lock(failure_mutex);
        if (!failure) failure = std::current_exception();
        next = n;  // stop the other workers early
      }
    }
  };
  std::vector<std::thread> threads;
  for (int t = 1; t < std::max(1, options.jobs); ++t) threads.emplace_back(worker);
  worker();
  for (auto& t : threads) t.join();
  if (failure) std::rethrow_exception(failure);
}

// Streams one video, handing the frames at `wanted` (increasing indices) to `sink`.
template <typename Sink>
void stream_video(const fs::path& video, int64_t expected_frames, const std::vector<int64_t>& wanted, Sink sink) {
  cv::VideoCapture cap(video.string(), cv::CAP_FFMPEG);
  if (!cap.isOpened()) throw Error("cannot open video", ErrorContext{video.string(), {}, {}, "the file is missing or not a valid mp4"});
  cv::Mat frame;
  int64_t index = 0;
  size_t k = 0;
  while (k < wanted.size()) {
    if (!cap.read(frame)) {
      throw Error("video truncated: decoded " + std::to_string(index) + " frames, timestamps list " +
                      std::to_string(expected_frames),
                  ErrorContext{video.string(), index, {}, "re-download or re-encode the video"});
    }
    while (k < wanted.size() && wanted[k] == index) sink(k++, frame);
    ++index;
  }
}

void write_video_frames(const EpisodePlan& plan, store::EpisodeWriter& writer,
                        ProgressBar* progress) {
  for (const CameraPlan& cam : plan.cameras) {
    // Colour and depth decode concurrently: each stream is sequential by nature.
    std::exception_ptr depth_failure;
    std::thread depth_thread([&] {
      try {
        stream_video(cam.depth_video, cam.depth_video_frames, cam.depth_video_index, [&](size_t k, const cv::Mat& f) {
          cv::Mat gray;
          cv::cvtColor(f, gray, cv::COLOR_BGR2GRAY);
          if (gray.rows != 2 * cam.info.height || gray.cols != cam.info.width)
            throw Error("depth video frame is " + std::to_string(gray.cols) + "x" + std::to_string(gray.rows) +
                            ", expected two stacked " + std::to_string(cam.info.width) + "x" + std::to_string(cam.info.height) + " byte planes",
                        ErrorContext{cam.depth_video.string(), static_cast<int64_t>(k), "depth", {}});
          // RH20T extract.py: top half low byte, bottom half high byte; x4 for L515.
          cv::Mat lo, hi, depth;
          gray.rowRange(0, cam.info.height).convertTo(lo, CV_16U);
          gray.rowRange(cam.info.height, 2 * cam.info.height).convertTo(hi, CV_16U);
          depth = hi * 256 + lo;
          if (cam.depth_times_four) depth = depth * 4;
          writer.write_depth(cam.info.serial, static_cast<int64_t>(k), depth);
        });
      } catch (...) {
        depth_failure = std::current_exception();
      }
    });
    try {
      stream_video(cam.color_video, cam.color_video_frames, cam.color_video_index, [&](size_t k, const cv::Mat& f) {
        if (f.cols != cam.info.width || f.rows != cam.info.height)
          throw Error("colour frame size changed mid-video", ErrorContext{cam.color_video.string(), static_cast<int64_t>(k), "color", {}});
        writer.write_color(cam.info.serial, static_cast<int64_t>(k), f);
        if (progress && &cam == &plan.cameras.back()) progress->add(1);
      });
    } catch (...) {
      depth_thread.join();
      throw;
    }
    depth_thread.join();
    if (depth_failure) std::rethrow_exception(depth_failure);
  }
}

}  // namespace

int64_t write_plan(const EpisodePlan& plan, const IngestOptions& options, ProgressBar* progress) {
  std::vector<std::string> serials;
  for (const auto& c : plan.cameras) serials.push_back(c.info.serial);
  store::EpisodeWriter writer(options.out, plan.name, serials);
  const bool video = !plan.cameras.empty() && !plan.cameras[0].color_video.empty();
  if (video) write_video_frames(plan, writer, progress);
  else write_png_frames(plan, options, writer, progress);
  std::map<std::string, std::vector<int64_t>> camera_ts;
  for (const auto& c : plan.cameras) camera_ts[c.info.serial] = c.timestamp_ms;
  store::EpisodeMeta meta = plan.meta;
  meta.dropped_frames = plan.dropped;
  writer.commit(meta, plan.timestamp_ms, plan.tcp_pose, plan.gripper_width_m, plan.joints, camera_ts, plan.gripper_command_m);
  return static_cast<int64_t>(plan.timestamp_ms.size());
}

}  // namespace histpol::ingest
