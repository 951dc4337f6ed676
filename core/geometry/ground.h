#pragma once
// Gravity alignment from the ground: the rotation that makes the ground
// plane under the sensor horizontal. Descriptors that bin by height (Scan
// Context) need it: 5 degrees of tilt moves a point 40 m away by 3.5 m.
#include <Eigen/Core>
#include <string>

#include "geometry/point_cloud.h"

namespace cairn {

struct LevelingConfig {
  float cell_m = 2.0f;     // ground candidates: the lowest point per cell
  float radius_m = 30.f;   // only cells within this horizontal radius
  float inlier_m = 0.25f;  // plane fit keeps cells within this of the plane
  int iterations = 4;
  float max_tilt_deg = 15.f;  // a steeper "ground" is not trusted: identity
};

struct GroundEstimate {
  Eigen::Matrix3d leveling = Eigen::Matrix3d::Identity();  // R: R * p has the ground normal along +z
  bool found = false;        // a plane was fitted within max_tilt_deg
  double tilt_deg = 0;       // of the fitted plane (also when refused as too steep)
  double height_m = 0;       // of the sensor above the plane
  std::string why_not;       // when not found
};
GroundEstimate EstimateGround(const PointCloud& cloud, const LevelingConfig& config = {});

// R such that R * p has the fitted ground normal along +z; identity when
// too few ground cells are found or the tilt exceeds max_tilt_deg.
Eigen::Matrix3d EstimateLeveling(const PointCloud& cloud, const LevelingConfig& config = {});

}  // namespace cairn
