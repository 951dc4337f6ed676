// Image files of the simulated camera, coded by core's image_codec
// (libjpeg, libpng): the simulator needs no OpenCV.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "camera/image_codec.h"
#include "io/text.h"
#include "sim/camera.h"

namespace cairn::sim {
namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

}  // namespace

Status WriteCameraImage(const CameraImage& image, const std::string& path, int jpeg_quality) {
  if (image.width <= 0 || image.height <= 0 || image.rgb.size() != static_cast<size_t>(image.width) * image.height * 3)
    return MakeError("camera image has no pixels or a wrong buffer size");
  const std::string ext = Lower(std::filesystem::path(path).extension().string());
  const int q = std::clamp(jpeg_quality, 1, 100);
  Image8 rgb{image.width, image.height, 3, image.rgb};
  if (ext == ".jpg" || ext == ".jpeg") {
    auto jpg = EncodeJpeg(rgb, q);
    if (!jpg) return MakeError(jpg.error());
    return WriteFileBytes(path, *jpg);
  }
  if (ext != ".png") return MakeError("camera image " + path + ": extension must be .png, .jpg or .jpeg");
  if (jpeg_quality < 100) {  // the artifacts a real camera pipeline leaves, kept losslessly
    auto jpg = EncodeJpeg(rgb, q);
    if (!jpg) return MakeError(jpg.error());
    auto back = DecodeImage(*jpg, 3);
    if (!back) return MakeError("decoding its own JPEG: " + back.error());
    rgb = std::move(back).value();
  }
  auto png = EncodePng(rgb);
  if (!png) return MakeError(png.error());
  return WriteFileBytes(path, *png);
}

Status WriteDepthPng16(const CameraImage& image, const std::string& path) {
  if (image.depth_m.size() != static_cast<size_t>(image.width) * image.height)
    return MakeError("camera image has no depth of its size");
  std::vector<uint16_t> mm(image.depth_m.size());
  for (int v = 0; v < image.height; ++v)
    for (int u = 0; u < image.width; ++u)
      mm[static_cast<size_t>(v) * image.width + u] =
          static_cast<uint16_t>(std::clamp(std::round(image.depth(u, v) * 1000.0), 0.0, 65535.0));
  auto png = EncodePng16(mm, image.width, image.height);
  if (!png) return MakeError(png.error());
  return WriteFileBytes(path, *png);
}

Result<CameraImage> ReadCameraImage(const std::string& path) {
  auto bytes = ReadFileBytes(path);
  if (!bytes) return MakeError(bytes.error());
  auto rgb = DecodeImage(*bytes, 3);
  if (!rgb) return MakeError(path + ": " + rgb.error());
  CameraImage img;
  img.width = rgb->width;
  img.height = rgb->height;
  img.rgb = std::move(rgb->pixels);
  return img;
}

}  // namespace cairn::sim
