// Measures the colour encodings the store could use, on realistic 640x480 frames: bytes per
// frame, encode and decode time, and random access, side by side in one run.
//   bench_color_encoding [FRAMES] [SHARED_DATA_DIR]
#include <algorithm>
#include <cmath>
#include <string>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <opencv2/videoio.hpp>
#include <vector>

#include "tests/benchmarks/ingest/real_frames.hpp"

namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

struct Row {
  const char* name;
  double kib_per_frame, encode_ms, decode_ms, random_access_ms;
  bool lossless;
  double psnr_db = 0;
};

// level < 0: no parameters, which makes OpenCV 4.6 use its speed path (SUB filter, Z_BEST_SPEED).
Row png_row(const char* name, const std::vector<cv::Mat>& frames, int level) {
  std::vector<double> enc, dec;
  double bytes = 0;
  for (const cv::Mat& f : frames) {
    std::vector<uint8_t> buf;
    auto t = Clock::now();
    if (level < 0) cv::imencode(".png", f, buf);
    else cv::imencode(".png", f, buf, {cv::IMWRITE_PNG_COMPRESSION, level});
    enc.push_back(ms_since(t));
    bytes += static_cast<double>(buf.size());
    t = Clock::now();
    const cv::Mat back = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
    dec.push_back(ms_since(t));
    if (cv::norm(back, f, cv::NORM_INF) != 0) std::fprintf(stderr, "PNG round trip is not lossless!\n");
  }
  return {name, bytes / frames.size() / 1024, median(enc), median(dec), median(dec), true, INFINITY};
}

Row video_row(const char* name, const std::vector<cv::Mat>& frames, const std::filesystem::path& file, int fourcc) {
  auto t = Clock::now();
  {
    cv::VideoWriter w(file.string(), fourcc, 30, frames[0].size(), true);
    if (!w.isOpened()) return {name, 0, 0, 0, 0, false};
    for (const cv::Mat& f : frames) w.write(f);
  }
  const double encode = ms_since(t) / frames.size();
  const double kib = std::filesystem::file_size(file) / 1024.0 / frames.size();
  cv::VideoCapture cap(file.string(), cv::CAP_FFMPEG);
  cv::Mat f;
  t = Clock::now();
  int n = 0;
  double psnr = 0;
  std::vector<cv::Mat> decoded;
  while (cap.read(f)) decoded.push_back(f.clone()), ++n;
  const double decode = ms_since(t) / std::max(1, n);
  for (int i = 0; i < n && i < static_cast<int>(frames.size()); ++i) psnr += cv::PSNR(decoded[i], frames[i]) / n;
  std::vector<double> seeks;
  for (int k = 0; k < 10; ++k) {
    cv::VideoCapture c(file.string(), cv::CAP_FFMPEG);
    const int target = (k * 37) % static_cast<int>(frames.size());
    t = Clock::now();
    c.set(cv::CAP_PROP_POS_FRAMES, target);
    c.read(f);
    seeks.push_back(ms_since(t));
  }
  return {name, kib, encode, decode, median(seeks), false, psnr};
}
}  // namespace

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 90;
  const histpol::bench::RealFrames source(argc > 2 ? argv[2] : HISTPOL_SHARED_DIR "/data");
  std::vector<cv::Mat> colors(n), depths(n);
  for (int i = 0; i < n; ++i) source.frame(i, colors[i], depths[i]);
  const auto tmp = std::filesystem::temp_directory_path() / "histpol_bench_color.mp4";
  std::vector<Row> rows = {
      png_row("colour PNG, no parameters: OpenCV speed path (store default)", colors, -1),
      png_row("colour PNG, zlib level 1", colors, 1),
      png_row("colour PNG, zlib level 9", colors, 9),
      video_row("colour H.264 MP4 (libx264 via OpenCV, lossy)", colors, tmp, cv::VideoWriter::fourcc('a', 'v', 'c', '1')),
      video_row("colour MPEG-4 Part 2 MP4 (mp4v, lossy)", colors, tmp, cv::VideoWriter::fourcc('m', 'p', '4', 'v')),
      png_row("depth PNG 16-bit, OpenCV speed path (store default)", depths, -1),
  };
  std::filesystem::remove(tmp);
  std::printf("%d frames, 640x480, median per frame\n\n", n);
  std::printf("| encoding | KiB/frame | encode ms | decode ms (sequential) | random access ms | PSNR dB |\n");
  std::printf("|---|---|---|---|---|---|\n");
  for (const Row& r : rows)
    std::printf("| %s | %.0f | %.2f | %.2f | %.2f | %s |\n", r.name, r.kib_per_frame, r.encode_ms, r.decode_ms,
                r.random_access_ms, r.lossless ? "lossless" : std::to_string(r.psnr_db).substr(0, 5).c_str());
  return 0;
}
