// Rasterizer internals: per-item vertex transform, near-plane clipping, span-based triangle
// filling with perspective-correct UVs, flat Lambert shading, and depth post-processing.
#include "libcore/sim/renderer.hpp"

#include <cmath>
#include <random>
#include <string>
#include <utility>

namespace histpol::sim {

Eigen::Matrix3d CameraModel::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

void scale_intrinsics(CameraModel& cam, double fx, double fy, double cx, double cy, int w0, int h0) {
  const double sx = static_cast<double>(cam.width) / w0, sy = static_cast<double>(cam.height) / h0;
  cam.fx = fx * sx;
  cam.fy = fy * sy;
  cam.cx = cx * sx;
  cam.cy = cy * sy;
}

namespace {

// A camera with RISE's 1280x720 intrinsics (fx, fy, cx, cy) rescaled to width x height. A 4:3
// image from a 16:9 calibration would stretch, so fx's scale applies to both axes (square
// pixels) and cy moves by half the height the crop adds or removes.
CameraModel rise_scaled_camera(std::string serial, int width, int height, double fx, double fy, double cx,
                               double cy) {
  CameraModel cam;
  cam.serial = std::move(serial);
  cam.width = width;
  cam.height = height;
  scale_intrinsics(cam, fx, fy, cx, cy, 1280, 720);
  cam.fy = cam.fx * (fy / fx);
  cam.cy = cy * cam.fx / fx + (height - 720 * cam.fx / fx) / 2.0;
  return cam;
}

}  // namespace

CameraModel default_global_camera(int width, int height) {
  CameraModel cam = rise_scaled_camera("750612070851", width, height, 922.37, 922.46, 637.55, 368.38);
  const Vec3 eye(1.02, 0.0, 0.50), target(0.46, 0.0, 0.0);
  const Vec3 z = (target - eye).normalized();
  const Vec3 x = z.cross(Vec3::UnitZ()).normalized();
  const Vec3 y = z.cross(x);
  Mat3 R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  cam.T_base_cam = make_pose(eye, R);
  return cam;
}

CameraModel default_wrist_camera(int width, int height) {
  return rise_scaled_camera("043322070878", width, height, 909.73, 909.66, 645.75, 349.66);
}

Eigen::Matrix4d default_T_icam_tcp() {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.block<3, 3>(0, 0) = rot_z(M_PI / 2);
  T.block<3, 1>(0, 3) = Vec3(0, 0.077, 0.2665);
  return T;
}

namespace {

struct ClipVert {
  Eigen::Vector3f p;
  float u, v;
};

constexpr float kAmbient = 0.42f, kDiffuse = 0.58f;  // sum <= 1: no overflow clamp needed

// Where triangles are drawn: the camera and its 1/z, BGR and id buffers.
struct Target {
  const CameraModel& cam;
  float* inv_depth;
  uint8_t* color;
  uint8_t* ids;
};

// Fills one camera-space triangle (all z >= near).
void fill_triangle(const Target& target, const ClipVert (&t)[3], float shade, const Texture& tex, uint8_t id) {
  const CameraModel& cam = target.cam;
  const int W = cam.width, H = cam.height;
  double sx[3], sy[3], w[3], uw[3], vw[3];
  for (int k = 0; k < 3; ++k) {
    w[k] = 1.0 / t[k].p.z();
    sx[k] = cam.fx * t[k].p.x() * w[k] + cam.cx;
    sy[k] = cam.fy * t[k].p.y() * w[k] + cam.cy;
    uw[k] = t[k].u * w[k];
    vw[k] = t[k].v * w[k];
  }
  const double area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0]);
  if (std::abs(area) < 1e-12) return;
  const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({sy[0], sy[1], sy[2]}))));
  const int y1 = std::min(H - 1, static_cast<int>(std::floor(std::max({sy[0], sy[1], sy[2]}))));
  const int xb0 = std::max(0, static_cast<int>(std::ceil(std::min({sx[0], sx[1], sx[2]}))));
  const int xb1 = std::min(W - 1, static_cast<int>(std::floor(std::max({sx[0], sx[1], sx[2]}))));
  if (y0 > y1 || xb0 > xb1) return;
  // Attribute planes a(x, y) = a0 + ax * x + ay * y, from the barycentric gradients.
  auto plane = [&](const double (&a)[3], double& a0, double& ax, double& ay) {
    ax = ((a[1] - a[0]) * (sy[2] - sy[0]) - (a[2] - a[0]) * (sy[1] - sy[0])) / area;
    ay = ((a[2] - a[0]) * (sx[1] - sx[0]) - (a[1] - a[0]) * (sx[2] - sx[0])) / area;
    a0 = a[0] - ax * sx[0] - ay * sy[0];
  };
  double w0, wx, wy, u0, ux, uy, v0, vx, vy;
  plane(w, w0, wx, wy);
  plane(uw, u0, ux, uy);
  plane(vw, v0, vx, vy);
  // Edge functions oriented so the inside is positive.
  const double sign = area > 0 ? 1.0 : -1.0;
  double ea[3], eb[3], ec[3];  // E = ea * x + eb * y + ec
  for (int k = 0; k < 3; ++k) {
    int i = k, j = (k + 1) % 3;
    ea[k] = sign * (sy[i] - sy[j]);
    eb[k] = sign * (sx[j] - sx[i]);
    ec[k] = sign * (sx[i] * sy[j] - sx[j] * sy[i]);
  }
  const int tsize = tex.size(), tmask = tsize - 1;
  const uint32_t* texels = tex.texels.data();
  const uint32_t shade_i = static_cast<uint32_t>(std::min(shade, 1.0f) * 256.0f);
  constexpr double kEps = 1e-7;
  for (int y = y0; y <= y1; ++y) {
    double xl = xb0, xr = xb1;
    bool empty = false;
    for (int k = 0; k < 3; ++k) {
      const double c = eb[k] * y + ec[k];
      if (std::abs(ea[k]) < 1e-12) {
        if (c < -kEps) empty = true;
      } else if (ea[k] > 0) {
        xl = std::max(xl, -c / ea[k] - kEps);
      } else {
        xr = std::min(xr, -c / ea[k] + kEps);
      }
    }
    if (empty) continue;
    const int xa = static_cast<int>(std::ceil(xl)), xe = static_cast<int>(std::floor(xr));
    if (xa > xe) continue;
    float wv = static_cast<float>(w0 + wx * xa + wy * y);
    float uv_u = static_cast<float>(u0 + ux * xa + uy * y);
    float uv_v = static_cast<float>(v0 + vx * xa + vy * y);
    const float fwx = static_cast<float>(wx), fux = static_cast<float>(ux), fvx = static_cast<float>(vx);
    float* zrow = target.inv_depth + static_cast<size_t>(y) * W;
    uint8_t* crow = target.color + static_cast<size_t>(y) * W * 3;
    uint8_t* irow = target.ids + static_cast<size_t>(y) * W;
    for (int x = xa; x <= xe; ++x, wv += fwx, uv_u += fux, uv_v += fvx) {
      if (wv <= zrow[x]) continue;
      zrow[x] = wv;
      const float z = 1.0f / wv;
      // Texture coordinates are kept positive by the 4096-tile offset, so truncation floors.
      const int iu = static_cast<int>(uv_u * z * tsize + 4096.0f * tsize) & tmask;
      const int iv = static_cast<int>(uv_v * z * tsize + 4096.0f * tsize) & tmask;
      const uint32_t texel = texels[iv * tsize + iu];
      // Red and blue shaded with one multiply: each 8-bit channel times shade_i <= 256 fits in
      // its 16-bit lane, so this equals shading the three channels one by one.
      const uint32_t rb = (((texel & 0x00ff00ffU) * shade_i) >> 8) & 0x00ff00ffU;
      uint8_t* px = crow + 3 * x;
      px[0] = static_cast<uint8_t>(rb >> 16);
      px[1] = static_cast<uint8_t>((((texel >> 8) & 0xff) * shade_i) >> 8);
      px[2] = static_cast<uint8_t>(rb);
      irow[x] = id;
    }
  }
}

}  // namespace

void Renderer::render(const CameraModel& cam, const std::vector<RenderItem>& items, RenderBuffers& out) {
  const int W = cam.width, H = cam.height;
  out.color_bgr.create(H, W, CV_8UC3);
  out.color_bgr.setTo(cv::Scalar(40, 40, 40));
  out.ids.create(H, W, CV_8UC1);
  out.ids.setTo(0);
  inv_depth_.create(H, W, CV_32FC1);
  inv_depth_.setTo(0);
  const Pose T_cam_base = cam.T_base_cam.inverse();
  // Light from above, slightly from the camera side, fixed in the base frame.
  const Eigen::Vector3f light_cam =
      (T_cam_base.linear() * Vec3(0.35, 0.25, 1.0).normalized()).cast<float>();
  const float near_z = static_cast<float>(cam.near_m);
  const Target target{cam, inv_depth_.ptr<float>(), out.color_bgr.ptr<uint8_t>(), out.ids.ptr<uint8_t>()};

  auto draw_mesh = [&](const Mesh& mesh, const Visual& vis, const Pose& T_base_obj, uint8_t id) {
    const Eigen::Matrix<float, 3, 4> M = (T_cam_base * T_base_obj).matrix().topRows<3>().cast<float>();
    cam_vertices_.resize(mesh.vertices.size());
    for (size_t i = 0; i < mesh.vertices.size(); ++i)
      cam_vertices_[i] = M.leftCols<3>() * mesh.vertices[i] + M.col(3);
    for (const Mesh::Tri& tri : mesh.tris) {
      const Eigen::Vector3f& a = cam_vertices_[tri.v[0]];
      const Eigen::Vector3f& b = cam_vertices_[tri.v[1]];
      const Eigen::Vector3f& c = cam_vertices_[tri.v[2]];
      if (a.z() < near_z && b.z() < near_z && c.z() < near_z) continue;
      Eigen::Vector3f n = (b - a).cross(c - a);
      if (n.dot(a) > 0) n = -n;  // two-sided: face the camera
      const float shade = kAmbient + kDiffuse * std::max(0.0f, n.normalized().dot(light_cam));
      const Texture& tex = *vis.textures[tri.tex];
      ClipVert in[3] = {{a, tri.uv[0], tri.uv[1]}, {b, tri.uv[2], tri.uv[3]}, {c, tri.uv[4], tri.uv[5]}};
      if (a.z() >= near_z && b.z() >= near_z && c.z() >= near_z) {
        fill_triangle(target, in, shade, tex, id);
        continue;
      }
      // Sutherland-Hodgman against z = near: at most four vertices, drawn as a fan.
      ClipVert poly[4];
      int n_poly = 0;
      for (int k = 0; k < 3; ++k) {
        const ClipVert& p = in[k];
        const ClipVert& q = in[(k + 1) % 3];
        const bool p_in = p.p.z() >= near_z, q_in = q.p.z() >= near_z;
        if (p_in) poly[n_poly++] = p;
        if (p_in != q_in) {
          const float s = (near_z - p.p.z()) / (q.p.z() - p.p.z());
          poly[n_poly++] = {p.p + s * (q.p - p.p), p.u + s * (q.u - p.u), p.v + s * (q.v - p.v)};
        }
      }
      for (int k = 1; k + 1 < n_poly; ++k) {
        const ClipVert t3[3] = {poly[0], poly[k], poly[k + 1]};
        fill_triangle(target, t3, shade, tex, id);
      }
    }
  };

  for (const RenderItem& item : items) {
    draw_mesh(item.visual->mesh, *item.visual, item.T_base_obj, item.id);
    if (item.show_extra && !item.visual->extra.tris.empty())
      draw_mesh(item.visual->extra, *item.visual, item.T_base_obj, item.id);
  }
  out.depth_m.create(H, W, CV_32FC1);
  for (int y = 0; y < H; ++y) {
    const float* src = inv_depth_.ptr<float>(y);
    float* dst = out.depth_m.ptr<float>(y);
    for (int x = 0; x < W; ++x) dst[x] = src[x] > 0 ? 1.0f / src[x] : 0.0f;
  }
}

cv::Mat depth_to_mm(const cv::Mat& depth_m) {
  cv::Mat mm;
  depth_to_mm(depth_m, mm);
  return mm;
}

void depth_to_mm(const cv::Mat& depth_m, cv::Mat& mm) {
  mm.create(depth_m.size(), CV_16UC1);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* src = depth_m.ptr<float>(y);
    uint16_t* dst = mm.ptr<uint16_t>(y);
    for (int x = 0; x < depth_m.cols; ++x)  // depth >= 0, so +0.5 and truncation round
      dst[x] = static_cast<uint16_t>(std::min(src[x] * 1000.0f + 0.5f, 65535.0f));
  }
}

void apply_depth_noise(cv::Mat& depth_mm, const cv::Mat& color_bgr, const DepthNoiseOptions& opts,
                       uint64_t seed) {
  if (!opts.enabled) return;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const cv::Mat src = depth_mm.clone();
  for (int y = 0; y < src.rows; ++y) {
    uint16_t* dst = depth_mm.ptr<uint16_t>(y);
    for (int x = 0; x < src.cols; ++x) {
      const int d = src.at<uint16_t>(y, x);
      if (d == 0) continue;
      bool edge = false;
      if (x + 1 < src.cols && std::abs(src.at<uint16_t>(y, x + 1) - d) > opts.edge_jump_mm) edge = true;
      if (y + 1 < src.rows && std::abs(src.at<uint16_t>(y + 1, x) - d) > opts.edge_jump_mm) edge = true;
      if (x > 0 && std::abs(src.at<uint16_t>(y, x - 1) - d) > opts.edge_jump_mm) edge = true;
      const cv::Vec3b c = color_bgr.at<cv::Vec3b>(y, x);
      const int luma = (29 * c[0] + 150 * c[1] + 77 * c[2]) >> 8;
      const double r = uni(rng);
      if ((edge && r < opts.edge_hole_prob) || (luma < opts.dark_luma && r < opts.dark_dropout_prob)) {
        dst[x] = 0;
        continue;
      }
      const double z_m = d / 1000.0;
      const double noisy = d + gauss(rng) * opts.sigma_at_1m_mm * z_m * z_m;
      dst[x] = static_cast<uint16_t>(std::clamp(std::lround(noisy), 1L, 65535L));
    }
  }
}

}  // namespace histpol::sim
