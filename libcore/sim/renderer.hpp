// A z-buffered software rasterizer producing RGB, depth and object-id images from a pinhole
// camera. No GPU: one core renders 640x480 RGB-D in a few milliseconds (docs/benchmarks.md).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "libcore/sim/mesh.hpp"
#include "libcore/sim/types.hpp"

namespace histpol::sim {

// Pinhole camera; camera frame is OpenCV's (x right, y down, z forward). Pixel centres sit at
// integer coordinates, so (u, v, depth) back-projects with the plain intrinsics.
struct CameraModel {
  std::string serial;
  int width = 640;
  int height = 480;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Pose T_base_cam = Pose::Identity();  // maps camera coordinates into the base frame
  double near_m = 0.03;

  Eigen::Matrix3d K() const;
};

// The D415-like global camera: RISE's 1280x720 intrinsics for serial 750612070851 scaled to
// `width` x `height` (0.5 at 640x480), looking at the table from the front-top.
CameraModel default_global_camera(int width = 640, int height = 480);
// The wrist camera (serial 043322070878): RISE's in-hand intrinsics scaled likewise. Its pose is
// T_base_tcp * T_tcp_cam and is set per frame.
CameraModel default_wrist_camera(int width = 640, int height = 480);
// RISE's INHAND_CAM_TCP hand-eye constant (maps TCP coordinates into wrist-camera coordinates).
Eigen::Matrix4d default_T_icam_tcp();
// Scales K from a (w0, h0) calibration to the requested size (crop-free, per-axis scale).
void scale_intrinsics(CameraModel& cam, double fx, double fy, double cx, double cy, int w0, int h0);

struct RenderItem {
  const Visual* visual = nullptr;
  Pose T_base_obj = Pose::Identity();
  uint8_t id = 0;
  bool show_extra = false;
};

struct RenderBuffers {
  cv::Mat color_bgr;  // CV_8UC3
  cv::Mat depth_m;    // CV_32FC1, z along the optical axis; 0 where nothing was hit
  cv::Mat ids;        // CV_8UC1, see kGripperId / kHandId in types.hpp
};

class Renderer {
 public:
  void render(const CameraModel& cam, const std::vector<RenderItem>& items, RenderBuffers& out);

 private:
  std::vector<Eigen::Vector3f> cam_vertices_;  // scratch, reused per item
  cv::Mat inv_depth_;                          // CV_32FC1 1/z buffer
};

// Realistic depth artefacts, applied to the uint16 mm image after quantisation.
struct DepthNoiseOptions {
  bool enabled = false;
  double sigma_at_1m_mm = 1.0;     // axial noise grows with z^2, as for active stereo
  double edge_jump_mm = 20.0;      // a depth step larger than this marks a depth edge
  double edge_hole_prob = 0.6;     // chance a pixel on a depth edge reads 0
  int dark_luma = 45;              // surfaces darker than this lose depth ...
  double dark_dropout_prob = 0.5;  // ... with this chance
};

// depth_m (float) -> uint16 millimetres, rounding; 0 stays 0 (no return).
cv::Mat depth_to_mm(const cv::Mat& depth_m);
void depth_to_mm(const cv::Mat& depth_m, cv::Mat& depth_mm);  // reuses depth_mm's buffer
void apply_depth_noise(cv::Mat& depth_mm, const cv::Mat& color_bgr, const DepthNoiseOptions& opts,
                       uint64_t seed);

}  // namespace histpol::sim
