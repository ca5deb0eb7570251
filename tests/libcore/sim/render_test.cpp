// The rasterizer: back-projected depth lands on the true surface; images are deterministic.
#include <gtest/gtest.h>

#include "libcore/sim/env.hpp"

namespace histpol::sim {
namespace {

// Distance from p to triangle abc (Ericson, Real-Time Collision Detection 5.1.5).
double point_triangle_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return (p - a).norm();
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return (p - b).norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return (p - c).norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  const double denom = 1.0 / (va + vb + vc);
  return (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm();
}

double distance_to_mesh(const Mesh& m, const Vec3& p) {
  double best = 1e9;
  for (const auto& t : m.tris)
    best = std::min(best, point_triangle_distance(p, m.vertices[t.v[0]].cast<double>(), m.vertices[t.v[1]].cast<double>(),
                                                  m.vertices[t.v[2]].cast<double>()));
  return best;
}

class BackProjection : public ::testing::TestWithParam<std::string> {};

// Every sampled object pixel of the uint16 depth image, back-projected with the intrinsics,
// lies within 1 mm of the object's mesh.
TEST_P(BackProjection, DepthLandsOnTheTrueSurfaceWithinOneMillimetre) {
  SimOptions o;
  o.task = GetParam();
  SimEnv env(o);
  env.reset(3);
  const Observation obs = env.observe();
  const CameraImage& img = obs.cameras[0];
  const CameraModel& cam = img.camera;
  int checked = 0;
  double worst = 0;
  for (int v = 1; v < cam.height; v += 7) {
    for (int u = 3; u < cam.width; u += 7) {
      const int id = img.exact.ids.at<uint8_t>(v, u);
      const int mm = img.depth_mm.at<uint16_t>(v, u);
      if (id == 0 || id > env.world().num_objects() || mm == 0) continue;
      const double z = mm / 1000.0;
      const Vec3 p_base = cam.T_base_cam * Vec3((u - cam.cx) * z / cam.fx, (v - cam.cy) * z / cam.fy, z);
      const Vec3 p_obj = env.world().pose(id - 1).inverse() * p_base;
      const ObjectState& o = env.world().object(id - 1);
      double d = distance_to_mesh(o.visual->mesh, p_obj);
      if (o.show_extra) d = std::min(d, distance_to_mesh(o.visual->extra, p_obj));
      worst = std::max(worst, d);
      ++checked;
    }
  }
  EXPECT_GT(checked, 100);
  EXPECT_LT(worst, 0.001) << "worst distance " << worst << " m over " << checked << " pixels";
}

INSTANTIATE_TEST_SUITE_P(Tasks, BackProjection, ::testing::Values("swap_hard", "guess_easy", "add_salt", "three_scoop"));

TEST(Renderer, TableTopBackProjectsOntoItsPlane) {
  SimEnv env(SimOptions{});
  env.reset(0);
  const Observation obs = env.observe();
  const CameraImage& img = obs.cameras[0];
  const CameraModel& cam = img.camera;
  int on_table = 0;
  for (int v = 0; v < cam.height; v += 5) {
    for (int u = 0; u < cam.width; u += 5) {
      if (img.exact.ids.at<uint8_t>(v, u) != 0) continue;
      const double z = img.depth_mm.at<uint16_t>(v, u) / 1000.0;
      const Vec3 p = cam.T_base_cam * Vec3((u - cam.cx) * z / cam.fx, (v - cam.cy) * z / cam.fy, z);
      const bool inside = p.x() > kTableXMin + 0.01 && p.x() < kTableXMax - 0.01 && p.y() > kTableYMin + 0.01 &&
                          p.y() < kTableYMax - 0.01 && std::abs(p.z()) < 0.01;
      if (!inside) continue;
      ++on_table;
      EXPECT_LT(std::abs(p.z()), 0.001) << "pixel " << u << "," << v;
    }
  }
  EXPECT_GT(on_table, 3000);
}

TEST(Renderer, GripperOccludesWhatIsBehindIt) {
  SimEnv env(SimOptions{});
  env.reset(0);
  const Observation obs = env.observe();
  EXPECT_GT(cv::countNonZero(obs.cameras[0].exact.ids == kGripperId), 1000);
}

TEST(Renderer, DefaultCameraMatchesTheD415Intrinsics) {
  const CameraModel cam = default_global_camera();
  EXPECT_EQ(cam.serial, "750612070851");
  EXPECT_NEAR(cam.fx, 922.37 / 2, 1e-9);
  EXPECT_NEAR(cam.fy, 922.46 / 2, 1e-9);
  EXPECT_NEAR(cam.cx, 637.55 / 2, 1e-9);
  EXPECT_NEAR(cam.cy, 368.38 / 2 + 60, 1e-9);  // 4:3 crop of the 16:9 sensor
}

TEST(Renderer, DepthNoiseAddsHolesAndKeepsMostPixels) {
  SimOptions o;
  o.depth_noise.enabled = true;
  SimEnv env(o);
  env.reset(1);
  const Observation obs = env.observe();
  const cv::Mat clean = depth_to_mm(obs.cameras[0].exact.depth_m);
  const int holes = cv::countNonZero(obs.cameras[0].depth_mm == 0) - cv::countNonZero(clean == 0);
  EXPECT_GT(holes, 100);
  EXPECT_LT(holes, clean.rows * clean.cols / 5);
}

TEST(Renderer, WristCameraSeesTheFingers) {
  SimOptions o;
  o.wrist_camera = true;
  SimEnv env(o);
  env.reset(0);
  const Observation obs = env.observe();
  ASSERT_EQ(obs.cameras.size(), 2u);
  EXPECT_EQ(obs.cameras[1].camera.serial, "043322070878");
  EXPECT_GT(cv::countNonZero(obs.cameras[1].exact.ids == kGripperId), 100);
}

}  // namespace
}  // namespace histpol::sim
