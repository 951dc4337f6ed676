#pragma once
// cairn.v1 CameraImage -> the camera path's CameraFrame, with the checks a
// server applies. Server-only: the thin client sends image bytes and never
// links the camera path (OpenCV).
#include <string>
#include <vector>

#include "common/result.h"
#include "localize/camera_localizer.h"
#include "cairn/v1/cairn.pb.h"

namespace cairn::server {

struct ImageLimits {
  size_t max_images = 8;              // per scan or submap
  size_t max_image_bytes = 16 << 20;  // encoded, per image
  uint64_t max_pixels = 40'000'000;   // decoded, per image: a small file may claim a huge image
  double max_translation_m = 100.0;   // of sensor_from_camera: a camera on the vehicle
};

// Errors name the field (e.g. "scan.images[0].intrinsics: fx_px ...").
Result<std::vector<CameraFrame>> ToCameraFrames(const google::protobuf::RepeatedPtrField<v1::CameraImage>& images,
                                                const std::string& field, const ImageLimits& limits = {});

}  // namespace cairn::server
