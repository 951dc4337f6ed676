#pragma once
// A pinhole camera rigidly mounted beside the LiDAR, rendered by ray casting
// the same Embree scene at the scan's pose (so image and scan are in sync).
// Surface colour is procedural in each object's own frame, independent of
// the LiDAR reflectivity model; lighting, exposure, white balance and noise
// come from a per-session CameraLook. Eigen only; image files are coded in
// camera_io.cpp.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "common/result.h"
#include "geometry/pose.h"
#include "sim/lidar.h"
#include "sim/world.h"

namespace cairn::sim {

// Camera pose in the sensor frame for a camera `forward_m` ahead of and
// `down_m` below the LiDAR, looking along sensor +x, pitched down.
Pose CameraMount(double forward_m, double down_m, double pitch_down_deg);

struct CameraConfig {
  int width = 1280, height = 960;
  double hfov_deg = 90.0;  // fx = fy from it; principal point at the image centre
  // Maps camera-frame points (x right, y down, z forward) into the sensor
  // frame (x forward, y left, z up).
  Pose camera_in_sensor = CameraMount(0.25, 0.3, 5.0);
  double near_m = 0.3;
  double far_m = 150.0;  // nothing farther is drawn (sky); the scene must be focused this far
  double fx() const;
  double fy() const { return fx(); }
  // Pixel centres sit at integer coordinates (OpenCV): the centre is (w-1)/2.
  double cx() const { return 0.5 * (width - 1); }
  double cy() const { return 0.5 * (height - 1); }
};
Status CheckCameraConfig(const CameraConfig& config);
// K = [fx 0 cx; 0 fy cy; 0 0 1].
Eigen::Matrix3d CameraIntrinsics(const CameraConfig& config);
// Velodyne -> camera ("Tr" of a KITTI calib.txt): camera_in_sensor^-1.
Pose VeloToCamera(const CameraConfig& config);

// Per-session appearance: light, camera response and compression.
struct CameraLook {
  std::string name = "day";
  double sun_azimuth_deg = 135.0;  // map frame, counter-clockwise from +x
  double sun_elevation_deg = 50.0;
  Eigen::Vector3d sun_rgb{1.0, 0.97, 0.92};       // direct light (linear, times cos incidence)
  Eigen::Vector3d ambient_rgb{0.30, 0.33, 0.38};  // sky light on an upward face
  Eigen::Vector3d sky_zenith{0.22, 0.40, 0.80}, sky_horizon{0.70, 0.78, 0.90};
  double haze_m = 1500.0;  // aerial perspective: colour fades to the horizon over this distance
  bool shadows = true;     // a shadow ray toward the sun per pixel
  double exposure = 0.85;  // gain on linear radiance
  Eigen::Vector3d white_balance = Eigen::Vector3d::Ones();  // per-channel gains
  double noise_sigma_dn = 1.5;                              // Gaussian sensor noise, in 8-bit levels of linear signal
  int jpeg_quality = 92;                                    // compression applied to every written image
};
// "day", "dusk", "overcast".
Result<CameraLook> CameraLookPreset(const std::string& name);
std::vector<std::string> CameraLookPresetNames();
// The look with sun, exposure, white balance, noise and quality perturbed
// from `seed`, so that two sessions never look exactly alike.
CameraLook JitterLook(const CameraLook& look, uint64_t seed);
// Unit vector toward the sun in the map frame.
Eigen::Vector3d SunDirection(const CameraLook& look);

struct CameraImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;      // row-major, 3 bytes per pixel
  std::vector<float> depth_m;    // along the optical axis (camera z), 0 where sky
  std::vector<Surface> surface;  // what each pixel shows (Surface::kCount: sky), for labels and checks
  const uint8_t* pixel(int u, int v) const { return &rgb[3 * (static_cast<size_t>(v) * width + u)]; }
  float depth(int u, int v) const { return depth_m[static_cast<size_t>(v) * width + u]; }
  Surface surface_at(int u, int v) const { return surface[static_cast<size_t>(v) * width + u]; }
};

// Renders the camera at `sensor_pose` (map frame, the LiDAR's pose). The
// scene must be focused around it out to config.far_m. Noise is keyed by
// `seed`; the result does not depend on `threads`.
CameraImage RenderCamera(const SimScene& scene, const Pose& sensor_pose, const CameraConfig& config,
                         const CameraLook& look, uint64_t seed, int threads = 1);

// Material of a surface point: linear albedo, a mirror fraction (glass
// reflects the sky) and coverage (chain-link fences: < 1, see through).
struct Material {
  Eigen::Vector3f albedo = Eigen::Vector3f::Constant(0.5f);
  float mirror = 0.f;
  float alpha = 1.f;
};
// Where a ray met a surface. `object` is null for the ground, curbs and
// markings (their texture lives in map xy); `footprint_m` is the pixel's
// size on the surface, over which patterns are box-filtered (no aliasing).
struct SurfacePoint {
  Eigen::Vector3f p = Eigen::Vector3f::Zero();   // map frame
  Eigen::Vector3f n = Eigen::Vector3f::UnitZ();  // unit, facing the viewer
  TriangleInfo info;
  const WorldObject* object = nullptr;
  float footprint_m = 0.f;
};
// Deterministic in the object's shape parameters and its local frame, so
// that the buildings of repeated block templates look alike and an object
// looks the same in every session. Never reads the reflectivity model.
Material SurfaceMaterial(const SurfacePoint& s);

// Object-local frame: x along the length axis (yaw), z up from the base.
Eigen::Vector3f ToObjectFrame(const WorldObject& o, const Eigen::Vector3f& p_map);
Eigen::Vector3f FromObjectFrame(const WorldObject& o, const Eigen::Vector3f& p_local);

// PNG or JPEG by the path's extension (.png, .jpg, .jpeg). A PNG holds the
// image after a JPEG round trip at `jpeg_quality`, so compression artifacts
// are present either way (quality >= 100: lossless PNG).
Status WriteCameraImage(const CameraImage& image, const std::string& path, int jpeg_quality);
// 16-bit PNG of depth in millimetres (0: none), as DecodeDepthPng16 reads.
Status WriteDepthPng16(const CameraImage& image, const std::string& path);
// Decodes a PNG/JPEG colour image (rgb only, depth empty).
Result<CameraImage> ReadCameraImage(const std::string& path);

}  // namespace cairn::sim
