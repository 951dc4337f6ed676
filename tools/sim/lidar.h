#pragma once
// Rotating multi-beam LiDAR cast against a World with Embree. The Embree
// scene holds the tiles around the sensor and is rebuilt as it moves on.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"
#include "geometry/point_cloud.h"
#include "geometry/pose.h"
#include "sim/world.h"

namespace cairn::sim {

struct LidarConfig {
  std::string name = "hdl64";
  std::vector<float> elevation_deg;  // one per beam; ring 0 is the top beam
  int azimuth_steps = 2048;          // columns per revolution
  double rotation_hz = 10.0;
  double min_range_m = 0.9;
  double max_range_m = 120.0;     // for a bright target; dark/grazing ones reach less
  double crop_range_m = 0.0;      // drop returns beyond (0: none); KITTI crops at ~80 m
  double fov_deg = 360.0;         // horizontal field of view centred on +x; the rest is blocked (the carrier's body)
  double range_noise_m = 0.02;    // 1-sigma
  double dropout = 0.01;          // random loss per ray
  double grazing_dropout = 0.03;  // extra loss, scaled by (1 - cos incidence)^4
  double intensity_noise = 0.13;  // log-normal sigma on intensity
  float intensity_max = 0.99f;
  // Ego vehicle in the sensor frame: rays into it give no return.
  bool ego_mask = false;
  Eigen::Vector3f ego_min = Eigen::Vector3f::Zero(), ego_max = Eigen::Vector3f::Zero();
};

// "hdl64" (Velodyne HDL-64E as on KITTI), "os1-64", "os2-128", "vlp16",
// "xt32" (a 32-beam +15..-16 degree unit as carried by robots and on foot).
Result<LidarConfig> LidarPreset(const std::string& name);
std::vector<std::string> LidarPresetNames();

struct WeatherConfig {
  double rate = 0.0;          // probability per ray of a spurious near return (rain/snow)
  double mean_range_m = 4.0;  // exponential range distribution of those returns
  double max_range_m = 25.0;
};

struct ScanConfig {
  uint64_t seed = 1;        // noise seed of the session
  uint64_t scan_index = 0;  // keys all per-ray randomness together with the seed
  WeatherConfig weather;
  bool ideal = false;  // no noise, dropout or pass-through (for geometry checks)
  int threads = 1;     // results do not depend on it
  int packet = 16;     // rays per Embree packet: 1, 4, 8 or 16 (16 fastest here)
};

struct Scan {
  PointCloud cloud;                 // sensor frame, ring and time_s filled
  std::vector<Surface> surface;     // per point
  std::vector<uint32_t> object_id;  // per point (0: ground, curb, marking, weather)
};

class SimScene {
 public:
  // `world` must outlive the scene.
  static Result<std::unique_ptr<SimScene>> Create(const World& world, size_t max_cached_tiles = 400);
  ~SimScene();
  SimScene(const SimScene&) = delete;
  SimScene& operator=(const SimScene&) = delete;

  // Ensures every tile within `radius` of xy is in the ray-tracing scene;
  // rebuilds (with a tile of slack) only when one is missing.
  Status Focus(const Eigen::Vector2d& xy, double radius);

  struct Hit {
    float t = 0.f;
    Eigen::Vector3f normal = Eigen::Vector3f::UnitZ();  // unit geometric normal
    TriangleInfo info;
  };
  // Closest hit along origin + t*dir (dir unit), t in [tnear, tfar].
  std::optional<Hit> Intersect(const Eigen::Vector3f& origin, const Eigen::Vector3f& dir, float tnear,
                               float tfar) const;

  size_t triangle_count() const;
  size_t tile_count() const;
  size_t rebuild_count() const;
  const World& world() const;

 private:
  SimScene();
  struct Impl;
  std::unique_ptr<Impl> impl_;
  friend Scan SimulateScan(const SimScene&, const Pose&, const LidarConfig&, const ScanConfig&);
};

// One revolution from `sensor_pose` (map frame; the scene must be focused
// around it). Points are ring-major, columns counter-clockwise from -x.
Scan SimulateScan(const SimScene& scene, const Pose& sensor_pose, const LidarConfig& lidar, const ScanConfig& config);

}  // namespace cairn::sim
