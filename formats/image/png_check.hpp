// Cheap PNG validation: walks the chunk list, checks every CRC and the IEND terminator, and reads
// the IHDR, so truncated or bit-flipped files are caught at I/O speed without inflating pixels.
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include <opencv2/core.hpp>

namespace histpol::image {

struct PngInfo {
  int width = 0;
  int height = 0;
  int bit_depth = 0;
  int color_type = 0;  // 0 gray, 2 RGB, 3 palette, 4 gray+alpha, 6 RGBA
  int channels() const;
};

// Throws histpol::Error naming `where` when the bytes are not a complete, uncorrupted PNG.
PngInfo check_png(std::span<const uint8_t> bytes, const std::string& where);

// Decodes with OpenCV, keeping 16-bit depth; throws naming `where` on failure.
cv::Mat decode_png(std::span<const uint8_t> bytes, const std::string& where, bool keep_depth);

}  // namespace histpol::image
