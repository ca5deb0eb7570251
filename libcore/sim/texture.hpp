// Procedural textures: tileable RGB images rich enough in corners and blobs for point tracking.
// The same (style, colour, seed) always gives the same texture, so identical objects look identical.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

namespace histpol::sim {

// Square, power-of-two, wrapping. Texels are packed 0x00BBGGRR.
struct Texture {
  int size_log2 = 7;
  std::vector<uint32_t> texels;
  int size() const { return 1 << size_log2; }
};

// Styles: 0 speckled paint, 1 stripes, 2 dots, 3 checker, 4 wood, 5 brushed metal, 6 skin, 7 plain.
enum TextureStyle : int {
  kSpeckle = 0, kStripes = 1, kDots = 2, kChecker = 3, kWood = 4, kMetal = 5, kSkin = 6, kPlain = 7
};

Texture make_texture(int style, uint32_t color_rgb, uint32_t seed, int size_log2 = 7);

// Cached by (style, colour, seed, size) so repeated resets do not regenerate textures.
std::shared_ptr<const Texture> cached_texture(int style, uint32_t color_rgb, uint32_t seed,
                                              int size_log2 = 7);

}  // namespace histpol::sim
