#pragma once
// Camera images in the map: pinhole cameras, ORB features of an image, and
// features anchored in 3D by the submap's own LiDAR points (or a depth
// image). Eigen only: OpenCV stays inside image_features.cpp and
// camera_pose.cpp, so nothing that includes this pays for its headers.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "geometry/point_cloud.h"
#include "geometry/pose.h"

namespace cairn {

// A calibrated camera. Keypoints are undistorted at extraction, so every
// later stage sees an ideal pinhole with these intrinsics.
struct PinholeCamera {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::vector<double> distortion;  // plumb_bob: k1 k2 p1 p2 [k3]; empty: none
  // The camera's pose in the sensor frame: camera-frame points (x right,
  // y down, z forward) -> the frame the image is placed in (a submap's frame
  // on ingest, the query's sensor frame on a query).
  Pose camera_in_sensor = Pose::Identity();
};
// Names the first bad field (size, focal length, centre, distortion, pose).
Status CheckCamera(const PinholeCamera& camera);
Eigen::Matrix3d CameraMatrix(const PinholeCamera& camera);

// A 256-bit ORB descriptor, compared by Hamming distance.
using OrbDescriptor = std::array<uint64_t, 4>;
// For the loops over many Hamming distances (matching, word assignment):
// GCC builds them twice, with and without POPCNT, and picks one when the
// program loads. The build targets plain x86-64, where a popcount is a
// dozen instructions; every x86-64 CPU since 2008 has the instruction.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define CAIRN_POPCNT_CLONES __attribute__((target_clones("popcnt", "default")))
#else
#define CAIRN_POPCNT_CLONES
#endif
inline int Hamming(const OrbDescriptor& a, const OrbDescriptor& b) {
  return __builtin_popcountll(a[0] ^ b[0]) + __builtin_popcountll(a[1] ^ b[1]) + __builtin_popcountll(a[2] ^ b[2]) +
         __builtin_popcountll(a[3] ^ b[3]);
}

struct ImageFeatures {
  int width = 0, height = 0;
  std::vector<Eigen::Vector2f> keypoints;  // undistorted pixel coordinates
  std::vector<OrbDescriptor> descriptors;  // one per keypoint
  size_t size() const { return keypoints.size(); }
};

struct ImageFeatureConfig {
  int max_features = 1500;
  float scale_factor = 1.2f;
  int levels = 8;
  int fast_threshold = 12;  // low: simulated and dusk images have soft contrast
  // Images wider than this are downscaled first (intrinsics follow): ORB's
  // cost grows with pixels, its repeatability hardly does beyond this.
  int max_width_px = 1280;
  // Local contrast equalised first (CLAHE): ORB's binary tests then see the
  // same texture at dusk as by day, and maps and queries of other light meet.
  bool equalize = true;
  // A Gaussian blur before CLAHE (0: none). Tried at 1 px against sensor
  // noise at dusk, with and without CLAHE: no better (docs/RESULTS.md).
  double blur_sigma_px = 0.0;
  // 1 raised Recall@1 on the validation towns but let a pose 1.2 m off pass
  // as reliable on the seed-77 town (docs/RESULTS.md): 2 kept.
  double clahe_clip = 2.0;
  int clahe_tiles = 8;
};

// Decodes a JPEG or PNG (by content) and extracts ORB features. The image
// must have the camera's size.
Result<ImageFeatures> ExtractImageFeatures(std::string_view encoded, const PinholeCamera& camera,
                                           const ImageFeatureConfig& config = {});

// A JPEG or PNG decoded and shrunk to width x height RGB, row-major, by
// OpenCV's INTER_AREA (as the image descriptor's training did; the aspect
// ratio is not kept). The image must be at least that large.
Result<std::vector<uint8_t>> ImageThumbnail(std::string_view encoded, int width, int height);

// Width and height of a JPEG or PNG (decodes it).
Result<Eigen::Vector2i> EncodedImageSize(std::string_view encoded);

// A 16-bit PNG depth image in millimetres (0: no depth), as metres.
struct DepthImage {
  int width = 0, height = 0;
  std::vector<float> depth_m;  // row-major, 0 where unknown
  float at(int u, int v) const { return depth_m[static_cast<size_t>(v) * width + u]; }
};
Result<DepthImage> DecodeDepthPng16(std::string_view png, float millimetres_per_unit = 1.0f);

// Features with a 3D position in the frame of the points they were lifted
// from (a submap's frame). Kept per submap as one blob.
struct AnchoredFeatures {
  std::vector<Eigen::Vector3f> points;
  std::vector<OrbDescriptor> descriptors;
  std::vector<int> keypoint;  // the ImageFeatures keypoint each was lifted from (not stored in the blob)
  size_t size() const { return points.size(); }
};

struct LiftConfig {
  int window_px = 3;          // keypoint's depth from projected points this close (radius)
  float min_depth_m = 0.3f;   // nearer points are the vehicle or noise
  float max_depth_m = 80.0f;  // depth of far points is too coarse to anchor a pose
  // Points in the window farther than the nearest by this fraction mean the
  // keypoint sits on a depth edge, where it may belong to either side.
  float edge_ratio = 0.08f;
  int min_window_points = 1;
};

// Lifts keypoints to 3D from `cloud` (in the frame the camera is placed in
// by camera.camera_in_sensor) projected through a depth buffer.
AnchoredFeatures LiftFeatures(const ImageFeatures& features, const PinholeCamera& camera, const PointCloud& cloud,
                              const LiftConfig& config = {});
// The same from a depth image aligned with the colour image.
AnchoredFeatures LiftFeaturesWithDepth(const ImageFeatures& features, const PinholeCamera& camera,
                                       const DepthImage& depth, const LiftConfig& config = {});
// Appends b to a (a submap with several keyframes).
void Append(AnchoredFeatures& a, const AnchoredFeatures& b);

// Blob (local-feature kind "orb_anchored"): magic "ANF1", u32 count, then
// count x (3 f32 point, 32 bytes descriptor).
std::string SerializeAnchoredFeatures(const AnchoredFeatures& f);
Result<AnchoredFeatures> DeserializeAnchoredFeatures(std::string_view blob);

}  // namespace cairn
