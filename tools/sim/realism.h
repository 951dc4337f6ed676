#pragma once
// Scan statistics for comparing simulated and real clouds, computed the same
// way for both (real KITTI clouds have no ring: it is estimated from the
// elevation angle against the sensor's beam table).
#include <string>
#include <utility>
#include <vector>

#include "geometry/point_cloud.h"

namespace cairn::sim {

struct StatsConfig {
  double ground_z_m = -1.4;          // sensor-frame z below which a point counts as ground
  std::vector<float> elevation_deg;  // beam table for ring estimation (ring 0 = top)
};

struct ScanStats {
  double points = 0;
  std::vector<double> range_fraction;      // over RangeEdges()
  std::vector<double> intensity_fraction;  // 10 bins over [0, 1)
  double ground_fraction = 0;
  double mean_range = 0;
  double mean_intensity = 0;
  std::vector<double> ring_points;  // per ring
};

const std::vector<double>& RangeEdges();  // 0 5 10 20 30 40 60 80 inf
ScanStats ComputeStats(const PointCloud& cloud, const StatsConfig& config);
ScanStats Average(const std::vector<ScanStats>& stats);
// Side-by-side table, one column per (name, stats).
std::string FormatStatsTable(const std::vector<std::pair<std::string, ScanStats>>& columns);

}  // namespace cairn::sim
