// Writes a RISE-layout source of realistic 640x480 RGB-D frames for the ingest benchmark:
//   make_ingest_source OUT EPISODES FRAMES_PER_EPISODE [SHARED_DATA_DIR]
#include <cstdio>
#include <cstdlib>

#include "formats/rise/rise_layout.hpp"
#include "libcore/base/pose.hpp"
#include "tests/benchmarks/ingest/real_frames.hpp"

using namespace histpol;

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: make_ingest_source OUT EPISODES FRAMES_PER_EPISODE [SHARED_DATA_DIR]\n");
    return 2;
  }
  const std::filesystem::path out = argv[1];
  const int episodes = std::atoi(argv[2]), frames = std::atoi(argv[3]);
  const bench::RealFrames source(argc > 4 ? argv[4] : HISTPOL_SHARED_DIR "/data");
  const std::string serial = "750612070851", calib_id = "1700000000000";
  Eigen::Matrix3d K;
  K << 922.37, 0, 637.55, 0, 922.46, 368.38, 0, 0, 1;  // RISE's 1280x720 intrinsics
  Pose7 calib_tcp;
  calib_tcp << 0.5, 0, 0.17, 0, 0, 1, 0;
  Pose7 cam_pose;
  cam_pose << 1.1, 0, 0.55, 0, 0, 0.9239, 0.3827;
  rise::write_calibration(out, rise::make_calibration(calib_id, {{serial, K}}, {{serial, pose7_to_matrix(cam_pose)}}, calib_tcp));
  cv::Mat color, depth;
  for (int e = 0; e < episodes; ++e) {
    char name[64];
    std::snprintf(name, sizeof name, "scene_%04d", e);
    rise::EpisodeWriter writer(out / "train" / name, calib_id);
    const int64_t t0 = 1700000000000 + 1000000LL * e;
    for (int i = 0; i < frames; ++i) {
      source.frame(i + 1000 * e, color, depth);
      writer.write_camera_frame(serial, t0 + 33 * i, color, depth);
      Pose7 tcp;
      tcp << 0.5 + 0.001 * i, 0, 0.2, 0, 0, 1, 0;
      writer.write_lowdim(t0 + 33 * i, tcp, 0.05, 0.05);
    }
    rise::EpisodeMetadata meta;
    meta.finish_time_ms = t0 + 33 * frames;
    writer.finish(meta);
  }
  std::printf("wrote %d episodes x %d frames (640x480 RGB-D) to %s\n", episodes, frames, out.c_str());
  return 0;
}
