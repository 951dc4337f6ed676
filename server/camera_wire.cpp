#include "server/camera_wire.h"

#include "api/convert.h"

namespace cairn::server {

Result<std::vector<CameraFrame>> ToCameraFrames(const google::protobuf::RepeatedPtrField<v1::CameraImage>& images,
                                                const std::string& field, const ImageLimits& limits) {
  if (static_cast<size_t>(images.size()) > limits.max_images)
    return MakeError(field + " has " + std::to_string(images.size()) + " images, over the limit of " +
                     std::to_string(limits.max_images));
  std::vector<CameraFrame> out;
  for (int i = 0; i < images.size(); ++i) {
    const v1::CameraImage& im = images[i];
    const std::string f = field + "[" + std::to_string(i) + "]";
    if (im.encoding() != "jpeg" && im.encoding() != "png" && !im.encoding().empty())
      return MakeError(f + ".encoding: '" + im.encoding() + "' is not supported; send \"jpeg\" or \"png\"");
    if (im.data().empty()) return MakeError(f + ".data is empty");
    if (im.data().size() > limits.max_image_bytes || im.depth_png16_mm().size() > limits.max_image_bytes)
      return MakeError(f + ".data: over the limit of " + std::to_string(limits.max_image_bytes) + " bytes per image");
    if (!im.has_intrinsics()) return MakeError(f + ".intrinsics is missing: a camera query needs its calibration");
    const v1::CameraIntrinsics& k = im.intrinsics();
    if (!k.distortion_model().empty() && k.distortion_model() != "plumb_bob")
      return MakeError(f + ".intrinsics.distortion_model: '" + k.distortion_model() +
                       "' is not supported; use plumb_bob (k1 k2 p1 p2 [k3]) or undistort on the vehicle");
    CameraFrame frame;
    if (static_cast<uint64_t>(k.width_px()) * k.height_px() > limits.max_pixels)
      return MakeError(f + ".intrinsics: " + std::to_string(k.width_px()) + "x" + std::to_string(k.height_px()) +
                       " is over the limit of " + std::to_string(limits.max_pixels) + " pixels per image");
    frame.camera.width = static_cast<int>(std::min<uint32_t>(k.width_px(), 1u << 20));
    frame.camera.height = static_cast<int>(std::min<uint32_t>(k.height_px(), 1u << 20));
    frame.camera.fx = k.fx_px();
    frame.camera.fy = k.fy_px();
    frame.camera.cx = k.cx_px();
    frame.camera.cy = k.cy_px();
    frame.camera.distortion.assign(k.distortion().begin(), k.distortion().end());
    if (im.has_sensor_from_camera()) {
      auto p = api::ToPose(im.sensor_from_camera(), f + ".sensor_from_camera", limits.max_translation_m);
      if (!p) return MakeError(p.error());
      frame.camera.camera_in_sensor = *p;
    }
    if (auto st = CheckCamera(frame.camera); !st.ok()) return MakeError(f + "." + st.error());
    frame.image = im.data();
    frame.depth_png16_mm = im.depth_png16_mm();
    out.push_back(std::move(frame));
  }
  return out;
}

}  // namespace cairn::server
