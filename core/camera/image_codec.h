#pragma once
// JPEG and PNG in memory, with libjpeg(-turbo) and libpng: the camera path
// decodes what vehicles send without OpenCV's imgcodecs (whose Debian build
// pulls GDAL into every image that ships the server), and the simulator
// writes its frames with the same code.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"

namespace cairn {

struct Image8 {
  int width = 0, height = 0, channels = 0;  // 1 (grey) or 3 (RGB)
  std::vector<uint8_t> pixels;              // row-major, interleaved
};

// A JPEG or PNG (told apart by its signature) as grey (channels 1) or RGB (3).
Result<Image8> DecodeImage(std::string_view bytes, int channels);
// Width and height from the file's header, without decoding the pixels.
Result<std::pair<int, int>> ImageDimensions(std::string_view bytes);
// A 16-bit single-channel PNG (depth images).
Result<std::vector<uint16_t>> DecodePng16(std::string_view bytes, int* width, int* height);

Result<std::string> EncodeJpeg(const Image8& image, int quality);
Result<std::string> EncodePng(const Image8& image);
Result<std::string> EncodePng16(const std::vector<uint16_t>& pixels, int width, int height);

}  // namespace cairn
