// PNG chunk walking with zlib's CRC-32.
#include "formats/image/png_check.hpp"

#include <zlib.h>

#include <cstring>
#include <opencv2/imgcodecs.hpp>

#include "libcore/base/error.hpp"

namespace histpol::image {
namespace {
constexpr uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
uint32_t be32(const uint8_t* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | uint32_t{p[3]};
}
[[noreturn]] void fail(const std::string& what, const std::string& where) {
  throw Error(what, ErrorContext{where, {}, {}, "the image is truncated or corrupt; re-export it from the recording"});
}
}  // namespace

int PngInfo::channels() const {
  switch (color_type) {
    case 0: return 1;
    case 2: return 3;
    case 3: return 3;
    case 4: return 2;
    case 6: return 4;
    default: return 0;
  }
}

PngInfo check_png(std::span<const uint8_t> bytes, const std::string& where) {
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kSignature, 8) != 0) fail("not a PNG file (bad signature)", where);
  PngInfo info;
  size_t pos = 8;
  bool first = true, saw_data = false;
  while (true) {
    if (bytes.size() - pos < 12) fail("PNG truncated: no IEND chunk", where);
    const uint32_t length = be32(bytes.data() + pos);
    if (length > bytes.size() - pos - 12) fail("PNG truncated inside a chunk", where);
    const uint8_t* type = bytes.data() + pos + 4;
    const uint8_t* data = type + 4;
    const uint32_t stored_crc = be32(data + length);
    const uint32_t crc = static_cast<uint32_t>(::crc32(::crc32(0, type, 4), data, length));
    if (crc != stored_crc) fail("PNG chunk CRC mismatch (corrupt data)", where);
    const std::string name(reinterpret_cast<const char*>(type), 4);
    if (first) {
      if (name != "IHDR" || length != 13) fail("PNG does not start with IHDR", where);
      info.width = static_cast<int>(be32(data));
      info.height = static_cast<int>(be32(data + 4));
      info.bit_depth = data[8];
      info.color_type = data[9];
      first = false;
    }
    if (name == "IDAT") saw_data = true;
    pos += 12 + length;
    if (name == "IEND") break;
  }
  if (!saw_data) fail("PNG has no image data", where);
  return info;
}

cv::Mat decode_png(std::span<const uint8_t> bytes, const std::string& where, bool keep_depth) {
  cv::Mat buf(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<uint8_t*>(bytes.data()));
  cv::Mat img = cv::imdecode(buf, keep_depth ? cv::IMREAD_UNCHANGED : cv::IMREAD_COLOR);
  if (img.empty()) fail("cannot decode PNG", where);
  return img;
}

}  // namespace histpol::image
