// ORB extraction and the image descriptor's thumbnail: one of the two
// translation units of the camera path that include OpenCV (decoding is
// image_codec's: no imgcodecs in the server).
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>

#include "camera/camera.h"
#include "camera/image_codec.h"

namespace cairn {

Status CheckCamera(const PinholeCamera& c) {
  if (c.width <= 0 || c.height <= 0 || c.width > 16384 || c.height > 16384)
    return Error{"intrinsics: width_px and height_px must be 1..16384 (got " + std::to_string(c.width) + "x" +
                 std::to_string(c.height) + ")"};
  if (!(std::isfinite(c.fx) && std::isfinite(c.fy) && c.fx >= 1 && c.fy >= 1 && c.fx <= 1e6 && c.fy <= 1e6))
    return Error{"intrinsics: fx_px and fy_px must be finite, 1..1e6 pixels"};
  if (!(std::isfinite(c.cx) && std::isfinite(c.cy) && c.cx >= 0 && c.cy >= 0 && c.cx <= c.width && c.cy <= c.height))
    return Error{"intrinsics: cx_px and cy_px must lie inside the image"};
  if (!c.distortion.empty() && c.distortion.size() != 4 && c.distortion.size() != 5)
    return Error{"intrinsics.distortion: plumb_bob needs 4 or 5 coefficients (k1 k2 p1 p2 [k3]), got " +
                 std::to_string(c.distortion.size())};
  for (double d : c.distortion)
    if (!std::isfinite(d) || std::abs(d) > 10) return Error{"intrinsics.distortion: coefficients must be finite and |k| <= 10"};
  if (!c.camera_in_sensor.matrix().allFinite()) return Error{"sensor_from_camera: must be finite"};
  return Status::Ok();
}

Eigen::Matrix3d CameraMatrix(const PinholeCamera& c) {
  Eigen::Matrix3d k;
  k << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1;
  return k;
}

Result<ImageFeatures> ExtractImageFeatures(std::string_view encoded, const PinholeCamera& camera,
                                           const ImageFeatureConfig& config) {
  if (auto st = CheckCamera(camera); !st.ok()) return Error{st.error()};
  // The header's size first: an image larger than its intrinsics say is
  // refused before its pixels are allocated and decoded.
  auto dims = ImageDimensions(encoded);
  if (!dims) return Error{dims.error()};
  if (dims->first != camera.width || dims->second != camera.height)
    return Error{"intrinsics: the image is " + std::to_string(dims->first) + "x" + std::to_string(dims->second) +
                 " but width_px x height_px say " + std::to_string(camera.width) + "x" + std::to_string(camera.height)};
  auto decoded = DecodeImage(encoded, 1);
  if (!decoded) return Error{decoded.error()};
  cv::Mat gray(decoded->height, decoded->width, CV_8UC1, decoded->pixels.data());
  if (gray.cols != camera.width || gray.rows != camera.height)
    return Error{"intrinsics: the image is " + std::to_string(gray.cols) + "x" + std::to_string(gray.rows) +
                 " but width_px x height_px say " + std::to_string(camera.width) + "x" + std::to_string(camera.height)};

  double scale = 1.0;
  if (config.max_width_px > 0 && gray.cols > config.max_width_px) {
    scale = static_cast<double>(config.max_width_px) / gray.cols;
    cv::resize(gray, gray, cv::Size(), scale, scale, cv::INTER_AREA);
  }
  if (config.blur_sigma_px > 0) cv::GaussianBlur(gray, gray, cv::Size(0, 0), config.blur_sigma_px);
  if (config.equalize) cv::createCLAHE(config.clahe_clip, cv::Size(config.clahe_tiles, config.clahe_tiles))->apply(gray, gray);
  auto orb = cv::ORB::create(config.max_features, config.scale_factor, config.levels, 31, 0, 2, cv::ORB::HARRIS_SCORE,
                             31, config.fast_threshold);
  std::vector<cv::KeyPoint> kps;
  cv::Mat desc;
  orb->detectAndCompute(gray, cv::noArray(), kps, desc);

  ImageFeatures out;
  out.width = camera.width;
  out.height = camera.height;
  if (kps.empty()) return out;
  std::vector<cv::Point2f> pts(kps.size());
  for (size_t i = 0; i < kps.size(); ++i) pts[i] = kps[i].pt * static_cast<float>(1.0 / scale);
  if (!camera.distortion.empty()) {
    cv::Mat k(3, 3, CV_64F);
    const Eigen::Matrix3d km = CameraMatrix(camera);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) k.at<double>(r, c) = km(r, c);
    std::vector<cv::Point2f> und;
    cv::undistortPoints(pts, und, k, camera.distortion, cv::noArray(), k);
    pts = std::move(und);
  }
  out.keypoints.reserve(kps.size());
  out.descriptors.reserve(kps.size());
  for (size_t i = 0; i < kps.size(); ++i) {
    // Undistortion with extreme coefficients diverges (inf or NaN): such a
    // keypoint is no observation.
    if (!std::isfinite(pts[i].x) || !std::isfinite(pts[i].y)) continue;
    OrbDescriptor d;
    std::memcpy(d.data(), desc.ptr<uint8_t>(static_cast<int>(i)), sizeof(d));
    out.keypoints.emplace_back(pts[i].x, pts[i].y);
    out.descriptors.push_back(d);
  }
  return out;
}

Result<std::vector<uint8_t>> ImageThumbnail(std::string_view encoded, int width, int height) {
  auto im = DecodeImage(encoded, 3);
  if (!im) return Error{im.error()};
  if (im->width < width || im->height < height)
    return Error{"the image is " + std::to_string(im->width) + "x" + std::to_string(im->height) +
                 ", smaller than the image descriptor's " + std::to_string(width) + "x" + std::to_string(height) +
                 " thumbnail"};
  const cv::Mat rgb(im->height, im->width, CV_8UC3, im->pixels.data());
  std::vector<uint8_t> out(static_cast<size_t>(width) * height * 3);
  cv::Mat thumb(height, width, CV_8UC3, out.data());
  cv::resize(rgb, thumb, thumb.size(), 0, 0, cv::INTER_AREA);
  return out;
}

Result<Eigen::Vector2i> EncodedImageSize(std::string_view encoded) {
  auto d = ImageDimensions(encoded);
  if (!d) return Error{d.error()};
  return Eigen::Vector2i(d->first, d->second);
}

Result<DepthImage> DecodeDepthPng16(std::string_view png, float millimetres_per_unit) {
  DepthImage d;
  auto px = DecodePng16(png, &d.width, &d.height);
  if (!px) return Error{"depth_png16_mm: " + px.error() + " (expected a 16-bit single-channel PNG)"};
  d.depth_m.resize(px->size());
  const float to_m = millimetres_per_unit / 1000.f;
  for (size_t i = 0; i < px->size(); ++i) d.depth_m[i] = (*px)[i] * to_m;
  return d;
}

}  // namespace cairn
