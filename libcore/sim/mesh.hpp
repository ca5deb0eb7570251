// Triangle meshes of the simulator's objects, the gripper, the human hand and the static scene.
// Meshes are built once per object (in the object's local frame: origin at the bottom centre,
// z up) and reused by the rasterizer every frame.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "libcore/sim/texture.hpp"
#include "libcore/sim/types.hpp"

namespace histpol::sim {

struct Mesh {
  struct Tri {
    uint32_t v[3];
    float uv[6];      // per corner (u, v) in texture tiles (wrapping)
    uint8_t tex = 0;  // index into the owner's texture slots
  };
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Tri> tris;

  // An axis-aligned box (in `T`'s frame) with a planar UV per face, `tile_m` metres per tile.
  void add_box(const Vec3& center, const Vec3& half, uint8_t tex, double tile_m,
               const Pose& T = Pose::Identity());
  // A surface of revolution about local z of the (r, z) profile, transformed by `T`.
  void add_lathe(const std::vector<Eigen::Vector2d>& profile, int segments, uint8_t tex,
                 double tile_m, const Pose& T = Pose::Identity());
  void add_quad(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d, uint8_t tex,
                float u_tiles, float v_tiles);
};

// Geometry plus the textures its triangles refer to. `extra` is drawn only when the object's
// `show_extra` flag is set (the candies on a loaded shovel).
struct Visual {
  Mesh mesh;
  Mesh extra;
  std::vector<std::shared_ptr<const Texture>> textures;
};

std::shared_ptr<const Visual> build_visual(const ObjectSpec& spec);

// Gripper parts in the TCP frame (z points out of the tool; fingertips at z = 0).
constexpr double kFingerHalfThickness = 0.006;
const Visual& gripper_body_visual();
const Visual& gripper_finger_visual();
// The human hand in its grasp frame (origin under the palm, forearm towards +y).
const Visual& hand_visual();
// Table (top at z = 0), floor and back wall.
const Visual& static_scene_visual();

// Table extent in the base frame.
constexpr double kTableXMin = 0.10, kTableXMax = 1.00, kTableYMin = -0.60, kTableYMax = 0.60;

}  // namespace histpol::sim
