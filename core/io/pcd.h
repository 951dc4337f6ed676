#pragma once
// PCD point clouds (PCL's format): DATA ascii, binary and binary_compressed
// (LZF). Reads x y z and, when present, intensity, ring and time (t/time).
#include <string>

#include "common/result.h"
#include <Eigen/Geometry>

#include "geometry/point_cloud.h"

namespace cairn {

struct CloudReadConfig {
  size_t max_points = 20'000'000;  // larger headers are rejected before allocating
  bool drop_nan_points = true;     // organized clouds mark invalid points with NaN
};

Result<PointCloud> ReadPcd(const std::string& path, const CloudReadConfig& config = {});
// Writes DATA binary with fields x y z intensity (+ ring, time when present).
Status WritePcd(const std::string& path, const PointCloud& cloud);
// The cloud moved by `to_map`, with x y z as F 8 (double): see WritePlyInFrame.
Status WritePcdInFrame(const std::string& path, const PointCloud& cloud, const Eigen::Isometry3d& to_map);

}  // namespace cairn
