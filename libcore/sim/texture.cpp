// Procedural texture synthesis: value noise plus a per-style pattern, all integer-seeded.
#include "libcore/sim/texture.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <tuple>

namespace histpol::sim {
namespace {

uint32_t hash32(uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352dU;
  x ^= x >> 15;
  x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}

// Tileable value noise with period `period` lattice cells over the texture.
float value_noise(float u, float v, int period, uint32_t seed) {
  float x = u * period, y = v * period;
  int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  float fx = x - x0, fy = y - y0;
  auto lattice = [&](int i, int j) {
    i = ((i % period) + period) % period;
    j = ((j % period) + period) % period;
    return (hash32(seed ^ hash32(static_cast<uint32_t>(i * 7919 + j * 104729))) & 0xffff) / 65535.0f;
  };
  float sx = fx * fx * (3 - 2 * fx), sy = fy * fy * (3 - 2 * fy);
  float a = lattice(x0, y0), b = lattice(x0 + 1, y0), c = lattice(x0, y0 + 1),
        d = lattice(x0 + 1, y0 + 1);
  return (a + (b - a) * sx) + ((c + (d - c) * sx) - (a + (b - a) * sx)) * sy;
}

float fbm(float u, float v, uint32_t seed) {
  float sum = 0, amp = 0.5f;
  int period = 4;
  for (int octave = 0; octave < 4; ++octave) {
    sum += amp * value_noise(u, v, period, seed + octave * 1013);
    amp *= 0.5f;
    period *= 2;
  }
  return sum;  // ~[0, 0.94]
}

uint32_t pack(float r, float g, float b) {
  auto c = [](float x) { return static_cast<uint32_t>(std::clamp(x, 0.0f, 1.0f) * 255.0f + 0.5f); };
  return c(r) | (c(g) << 8) | (c(b) << 16);
}

}  // namespace

Texture make_texture(int style, uint32_t color_rgb, uint32_t seed, int size_log2) {
  Texture tex;
  tex.size_log2 = size_log2;
  const int n = tex.size();
  tex.texels.resize(static_cast<size_t>(n) * n);
  const float base[3] = {((color_rgb >> 16) & 0xff) / 255.0f, ((color_rgb >> 8) & 0xff) / 255.0f,
                         (color_rgb & 0xff) / 255.0f};
  // A contrasting accent colour derived from the base, for patterns.
  const float accent[3] = {1.0f - 0.8f * base[2], 0.3f + 0.6f * base[0], 1.0f - 0.7f * base[1]};
  const uint32_t s = hash32(seed * 2654435761U + static_cast<uint32_t>(style));
  // Dot centres for the dots style: a jittered grid so dots tile.
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const float u = (i + 0.5f) / n, v = (j + 0.5f) / n;
      const float noise = fbm(u, v, s);
      float k = 0.75f + 0.45f * noise;  // brightness modulation
      float mix = 0.0f;                 // 0 base .. 1 accent
      switch (style) {
        case kStripes: {
          float w = std::sin((u * 6 + 0.15f * noise) * 2 * static_cast<float>(M_PI));
          mix = w > 0.3f ? 1.0f : 0.0f;
          break;
        }
        case kDots: {
          const int cells = 6;
          float cx = u * cells, cy = v * cells;
          int ci = static_cast<int>(cx), cj = static_cast<int>(cy);
          uint32_t h = hash32(s ^ static_cast<uint32_t>(ci * 31 + cj * 977));
          float ox = 0.3f + 0.4f * ((h & 0xff) / 255.0f), oy = 0.3f + 0.4f * (((h >> 8) & 0xff) / 255.0f);
          float rad = 0.18f + 0.14f * (((h >> 16) & 0xff) / 255.0f);
          float dx = cx - ci - ox, dy = cy - cj - oy;
          mix = dx * dx + dy * dy < rad * rad ? 1.0f : 0.0f;
          break;
        }
        case kChecker: {
          int a = static_cast<int>(u * 8), b = static_cast<int>(v * 8);
          mix = ((a + b) & 1) ? 0.85f : 0.0f;
          k = 0.8f + 0.3f * noise;
          break;
        }
        case kWood: {
          float ring = std::sin((v * 14 + 3.0f * fbm(u * 0.5f, v, s + 7)) * 2 * static_cast<float>(M_PI));
          k = 0.72f + 0.18f * ring + 0.25f * noise;
          break;
        }
        case kMetal: {
          k = 0.8f + 0.25f * value_noise(u * 0.05f, v, 64, s) + 0.1f * noise;
          break;
        }
        case kSkin:
          k = 0.9f + 0.15f * noise;
          break;
        case kPlain:
          k = 0.95f + 0.1f * noise;
          break;
        default: {  // speckle: sparse dark and bright flecks on noisy paint
          uint32_t h = hash32(s ^ static_cast<uint32_t>(j * n + i));
          if ((h & 0xff) < 10) mix = 1.0f;
          if (((h >> 8) & 0xff) < 6) k *= 0.35f;
          break;
        }
      }
      float rgb[3];
      for (int c = 0; c < 3; ++c) rgb[c] = k * (base[c] * (1 - mix) + accent[c] * mix);
      tex.texels[static_cast<size_t>(j) * n + i] = pack(rgb[0], rgb[1], rgb[2]);
    }
  }
  return tex;
}

std::shared_ptr<const Texture> cached_texture(int style, uint32_t color_rgb, uint32_t seed,
                                              int size_log2) {
  static std::mutex mutex;
  static std::map<std::tuple<int, uint32_t, uint32_t, int>, std::shared_ptr<const Texture>> cache;
  const auto key = std::make_tuple(style, color_rgb, seed, size_log2);
  {
    std::lock_guard<std::mutex> lock(mutex);
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
  }
  auto tex = std::make_shared<const Texture>(make_texture(style, color_rgb, seed, size_log2));
  std::lock_guard<std::mutex> lock(mutex);
  return cache.emplace(key, tex).first->second;
}

}  // namespace histpol::sim
