// Mesh builders: boxes, lathed profiles, and the per-kind object models.
#include "libcore/sim/mesh.hpp"

#include <cmath>

namespace histpol::sim {
namespace {

Eigen::Vector3f to_f(const Vec3& v) { return v.cast<float>(); }

void push_tri(Mesh& m, uint32_t a, uint32_t b, uint32_t c, const float uv[6], uint8_t tex) {
  const Eigen::Vector3f& pa = m.vertices[a];
  if ((m.vertices[b] - pa).cross(m.vertices[c] - pa).squaredNorm() < 1e-14f) return;  // degenerate
  Mesh::Tri t;
  t.v[0] = a, t.v[1] = b, t.v[2] = c;
  for (int i = 0; i < 6; ++i) t.uv[i] = uv[i];
  t.tex = tex;
  m.tris.push_back(t);
}

std::vector<Eigen::Vector2d> cup_profile(double rb, double rt, double h, double wall) {
  return {{0, 0}, {rb, 0}, {rt, h}, {rt - wall, h}, {rb - wall, wall}, {0, wall}};
}

std::vector<Eigen::Vector2d> ellipsoid_profile(double r, double hz, double z0, int n) {
  std::vector<Eigen::Vector2d> p;
  for (int i = 0; i <= n; ++i) {
    double a = -M_PI / 2 + M_PI * i / n;
    p.push_back({r * std::cos(a), z0 + hz * (1 + std::sin(a))});
  }
  return p;
}

void add_cylinder(Mesh& m, double r, double z0, double z1, int seg, uint8_t tex, double tile,
                  const Pose& T = Pose::Identity()) {
  m.add_lathe({{0, z0}, {r, z0}, {r, z1}, {0, z1}}, seg, tex, tile, T);
}

}  // namespace

void Mesh::add_box(const Vec3& c, const Vec3& h, uint8_t tex, double tile_m, const Pose& T) {
  // Six faces; each is (origin corner, axis a, axis b) in box coordinates.
  const Vec3 ax[3] = {Vec3::UnitX() * 2 * h.x(), Vec3::UnitY() * 2 * h.y(), Vec3::UnitZ() * 2 * h.z()};
  const Vec3 lo = c - h;
  struct Face { Vec3 o; int a, b; };
  const Face faces[6] = {{lo, 0, 1}, {lo + ax[2], 0, 1}, {lo, 0, 2},
                         {lo + ax[1], 0, 2}, {lo, 1, 2}, {lo + ax[0], 1, 2}};
  for (const Face& f : faces) {
    Vec3 p0 = f.o, p1 = f.o + ax[f.a], p2 = f.o + ax[f.a] + ax[f.b], p3 = f.o + ax[f.b];
    add_quad(T * p0, T * p1, T * p2, T * p3, tex, static_cast<float>(ax[f.a].norm() / tile_m),
             static_cast<float>(ax[f.b].norm() / tile_m));
  }
}

void Mesh::add_quad(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d, uint8_t tex,
                    float u_tiles, float v_tiles) {
  uint32_t i = static_cast<uint32_t>(vertices.size());
  vertices.push_back(to_f(a));
  vertices.push_back(to_f(b));
  vertices.push_back(to_f(c));
  vertices.push_back(to_f(d));
  const float uv0[6] = {0, 0, u_tiles, 0, u_tiles, v_tiles};
  const float uv1[6] = {0, 0, u_tiles, v_tiles, 0, v_tiles};
  push_tri(*this, i, i + 1, i + 2, uv0, tex);
  push_tri(*this, i, i + 2, i + 3, uv1, tex);
}

void Mesh::add_lathe(const std::vector<Eigen::Vector2d>& profile, int segments, uint8_t tex,
                     double tile_m, const Pose& T) {
  double r_max = 0;
  for (const auto& p : profile) r_max = std::max(r_max, p.x());
  const float u_rep = static_cast<float>(std::max(1.0, std::round(2 * M_PI * r_max / tile_m)));
  std::vector<double> arc(profile.size(), 0.0);
  for (size_t k = 1; k < profile.size(); ++k) arc[k] = arc[k - 1] + (profile[k] - profile[k - 1]).norm();
  const uint32_t base = static_cast<uint32_t>(vertices.size());
  const int cols = segments + 1;  // duplicate seam column for UV continuity
  for (size_t k = 0; k < profile.size(); ++k) {
    for (int s = 0; s < cols; ++s) {
      double a = 2 * M_PI * s / segments;
      vertices.push_back(to_f(T * Vec3(profile[k].x() * std::cos(a), profile[k].x() * std::sin(a),
                                       profile[k].y())));
    }
  }
  for (size_t k = 0; k + 1 < profile.size(); ++k) {
    float v0 = static_cast<float>(arc[k] / tile_m), v1 = static_cast<float>(arc[k + 1] / tile_m);
    for (int s = 0; s < segments; ++s) {
      float u0 = u_rep * s / segments, u1 = u_rep * (s + 1) / segments;
      uint32_t a = base + k * cols + s, b = a + 1, c = a + cols + 1, d = a + cols;
      const float t0[6] = {u0, v0, u1, v0, u1, v1};
      const float t1[6] = {u0, v0, u1, v1, u0, v1};
      push_tri(*this, a, b, c, t0, tex);
      push_tri(*this, a, c, d, t1, tex);
    }
  }
}

std::shared_ptr<const Visual> build_visual(const ObjectSpec& s) {
  auto v = std::make_shared<Visual>();
  const auto& d = s.dims;
  v->textures.push_back(cached_texture(s.texture_style, s.color_rgb, s.texture_seed));
  Mesh& m = v->mesh;
  switch (s.kind) {
    case Kind::Coaster:
      add_cylinder(m, d[0], 0, d[1], 40, 0, 0.06);
      break;
    case Kind::Cup:
    case Kind::BigCup:
      m.add_lathe(cup_profile(d[0], d[1], d[2], d[3]), 40, 0, 0.06);
      break;
    case Kind::Bowl: {
      // A rounded bowl: three-segment outer wall.
      const double rb = d[0], rt = d[1], h = d[2], w = d[3];
      m.add_lathe({{0, 0}, {rb, 0}, {0.5 * (rb + rt) + 0.012, 0.45 * h}, {rt, h}, {rt - w, h},
                   {0.5 * (rb + rt) + 0.012 - w, 0.45 * h}, {rb - w, w}, {0, w}},
                  48, 0, 0.08);
      break;
    }
    case Kind::Bottle: {
      const double r = d[0], h = d[1], rn = 0.45 * r;
      m.add_lathe({{0, 0}, {r, 0}, {r, 0.62 * h}, {rn, 0.8 * h}, {rn, 0.88 * h}, {0, 0.88 * h}}, 36, 0,
                  0.05);
      v->textures.push_back(cached_texture(kPlain, 0xE8E8E8, s.texture_seed + 1));
      add_cylinder(m, rn * 1.15, 0.88 * h, h, 24, 1, 0.03);  // cap with pour holes
      break;
    }
    case Kind::LidBox: {
      const double hs = d[0], h = d[1], w = d[2];
      m.add_box(Vec3(0, 0, w / 2), Vec3(hs, hs, w / 2), 0, 0.08);
      m.add_box(Vec3(hs - w / 2, 0, h / 2), Vec3(w / 2, hs, h / 2), 0, 0.08);
      m.add_box(Vec3(-hs + w / 2, 0, h / 2), Vec3(w / 2, hs, h / 2), 0, 0.08);
      m.add_box(Vec3(0, hs - w / 2, h / 2), Vec3(hs - w, w / 2, h / 2), 0, 0.08);
      m.add_box(Vec3(0, -hs + w / 2, h / 2), Vec3(hs - w, w / 2, h / 2), 0, 0.08);
      break;
    }
    case Kind::Lid: {
      const double hs = d[0], t = d[1], kh = d[2], kz = d[3];
      m.add_box(Vec3(0, 0, t / 2), Vec3(hs, hs, t / 2), 0, 0.08);
      v->textures.push_back(cached_texture(kSpeckle, 0x303030, s.texture_seed + 1));
      m.add_box(Vec3(0, 0, t + kz / 2), Vec3(kh, kh, kz / 2), 1, 0.03);
      break;
    }
    case Kind::CandyBin: {
      const double hx = d[0], hy = d[1], h = d[2], w = d[3];
      m.add_box(Vec3(0, 0, w / 2), Vec3(hx, hy, w / 2), 0, 0.08);
      m.add_box(Vec3(hx - w / 2, 0, h / 2), Vec3(w / 2, hy, h / 2), 0, 0.08);
      m.add_box(Vec3(-hx + w / 2, 0, h / 2), Vec3(w / 2, hy, h / 2), 0, 0.08);
      m.add_box(Vec3(0, hy - w / 2, h / 2), Vec3(hx - w, w / 2, h / 2), 0, 0.08);
      m.add_box(Vec3(0, -hy + w / 2, h / 2), Vec3(hx - w, w / 2, h / 2), 0, 0.08);
      // A bed of candies inside (decoration: the bin never empties).
      v->textures.push_back(cached_texture(kDots, 0xF0C020, s.texture_seed + 1));
      m.add_box(Vec3(0, 0, w + 0.01), Vec3(hx - w, hy - w, 0.01), 1, 0.04);
      uint32_t h32 = s.texture_seed * 2654435761U;
      for (int i = 0; i < 14; ++i) {
        h32 = h32 * 1664525U + 1013904223U;
        double px = ((h32 >> 8) % 1000 / 1000.0 - 0.5) * 2 * (hx - w - 0.012);
        h32 = h32 * 1664525U + 1013904223U;
        double py = ((h32 >> 8) % 1000 / 1000.0 - 0.5) * 2 * (hy - w - 0.012);
        m.add_lathe(ellipsoid_profile(0.011, 0.007, w + 0.014, 5), 10, 1, 0.02,
                    make_pose(Vec3(px, py, 0)));
      }
      break;
    }
    case Kind::Shovel: {
      const double lh = d[0], lb = d[1], bw = d[2];
      v->textures.push_back(cached_texture(kWood, 0xA0703C, s.texture_seed + 1));
      m.add_box(Vec3(lh / 2, 0, 0.012), Vec3(lh / 2, 0.01, 0.008), 1, 0.05);  // handle
      m.add_box(Vec3(-lb / 2, 0, 0.002), Vec3(lb / 2, bw, 0.002), 0, 0.05);   // blade floor
      m.add_box(Vec3(-lb / 2, bw, 0.01), Vec3(lb / 2, 0.002, 0.01), 0, 0.05);
      m.add_box(Vec3(-lb / 2, -bw, 0.01), Vec3(lb / 2, 0.002, 0.01), 0, 0.05);
      m.add_box(Vec3(-0.002, 0, 0.01), Vec3(0.002, bw, 0.01), 0, 0.05);
      v->textures.push_back(cached_texture(kDots, 0xE03070, s.texture_seed + 2));
      for (int i = 0; i < 5; ++i)
        v->extra.add_lathe(ellipsoid_profile(0.009, 0.006, 0.004, 5), 10, 2, 0.02,
                           make_pose(Vec3(-lb * (0.2 + 0.15 * i), (i % 2 ? 0.3 : -0.3) * bw, 0)));
      break;
    }
    case Kind::Toy: {
      const double sz = d[1];
      v->textures.push_back(cached_texture(kSpeckle, 0x202020, s.texture_seed + 1));
      if (d[0] < 0.5) {  // duck: body, head, beak
        m.add_lathe(ellipsoid_profile(sz * 0.5, sz * 0.3, 0, 10), 24, 0, 0.03);
        m.add_lathe(ellipsoid_profile(sz * 0.28, sz * 0.28, sz * 0.5, 8), 18, 0, 0.03,
                    make_pose(Vec3(sz * 0.18, 0, 0)));
        m.add_box(Vec3(sz * 0.52, 0, sz * 0.8), Vec3(sz * 0.1, sz * 0.08, sz * 0.04), 1, 0.02);
      } else if (d[0] < 1.5) {  // block with a smaller block on top
        m.add_box(Vec3(0, 0, sz * 0.35), Vec3(sz * 0.45, sz * 0.45, sz * 0.35), 0, 0.03);
        m.add_box(Vec3(0, 0, sz * 0.85), Vec3(sz * 0.25, sz * 0.25, sz * 0.15), 1, 0.03);
      } else {  // tower of cylinders
        add_cylinder(m, sz * 0.45, 0, sz * 0.5, 24, 0, 0.03);
        add_cylinder(m, sz * 0.3, sz * 0.5, sz * 1.0, 20, 1, 0.03);
      }
      break;
    }
    case Kind::Candy:
      m.add_lathe(ellipsoid_profile(d[0], d[0] * 0.7, 0, 6), 12, 0, 0.02);
      break;
  }
  return v;
}

const Visual& gripper_body_visual() {
  static const Visual v = [] {
    Visual g;
    g.textures.push_back(cached_texture(kMetal, 0x505860, 11));
    g.textures.push_back(cached_texture(kSpeckle, 0xC8C8C8, 12));
    g.mesh.add_box(Vec3(0, 0, -0.075), Vec3(0.025, 0.062, 0.015), 0, 0.05);
    add_cylinder(g.mesh, 0.04, -0.16, -0.09, 32, 1, 0.06);   // gripper body
    add_cylinder(g.mesh, 0.03, -0.29, -0.16, 32, 1, 0.06);   // flange (the wrist camera sits beside it)
    add_cylinder(g.mesh, 0.045, -0.60, -0.29, 32, 1, 0.08);  // last arm link
    return g;
  }();
  return v;
}

const Visual& gripper_finger_visual() {
  static const Visual v = [] {
    Visual g;
    g.textures.push_back(cached_texture(kChecker, 0x383838, 13));
    g.mesh.add_box(Vec3(0, 0, -0.03), Vec3(0.012, kFingerHalfThickness, 0.03), 0, 0.02);
    return g;
  }();
  return v;
}

const Visual& hand_visual() {
  static const Visual v = [] {
    Visual h;
    h.textures.push_back(cached_texture(kSkin, 0xE0AC8C, 21));
    h.textures.push_back(cached_texture(kStripes, 0x3050A0, 22));  // sleeve
    Mesh& m = h.mesh;
    m.add_box(Vec3(0, 0.02, 0.035), Vec3(0.042, 0.048, 0.012), 0, 0.05);       // palm
    for (int f = 0; f < 4; ++f)                                                  // fingers
      m.add_box(Vec3(-0.03 + 0.02 * f, -0.045, 0.022), Vec3(0.008, 0.025, 0.008), 0, 0.03);
    m.add_box(Vec3(0.05, 0.01, 0.02), Vec3(0.008, 0.02, 0.008), 0, 0.03);      // thumb
    const Pose arm = make_pose(Vec3(0, 0.06, 0.05), rot_x(-M_PI / 2 + 0.35));
    add_cylinder(m, 0.034, 0.0, 0.12, 24, 0, 0.05, arm);                       // wrist
    add_cylinder(m, 0.045, 0.12, 0.55, 24, 1, 0.08, arm);                      // sleeve
    return h;
  }();
  return v;
}

const Visual& static_scene_visual() {
  static const Visual v = [] {
    Visual s;
    s.textures.push_back(cached_texture(kWood, 0xC09060, 31, 8));
    s.textures.push_back(cached_texture(kPlain, 0x707478, 32));
    s.textures.push_back(cached_texture(kPlain, 0xB0B4A8, 33));
    const double xm = 0.5 * (kTableXMin + kTableXMax), ym = 0.5 * (kTableYMin + kTableYMax);
    s.mesh.add_box(Vec3(xm, ym, -0.02),
                   Vec3(0.5 * (kTableXMax - kTableXMin), 0.5 * (kTableYMax - kTableYMin), 0.02), 0, 0.5);
    const double zf = -0.75;
    s.mesh.add_quad(Vec3(-0.6, -3, zf), Vec3(4, -3, zf), Vec3(4, 3, zf), Vec3(-0.6, 3, zf), 1, 9, 12);
    s.mesh.add_quad(Vec3(-0.6, -3, zf), Vec3(-0.6, 3, zf), Vec3(-0.6, 3, 2.0), Vec3(-0.6, -3, 2.0), 2, 8, 4);
    return s;
  }();
  return v;
}

}  // namespace histpol::sim
