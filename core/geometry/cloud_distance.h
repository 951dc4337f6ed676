#pragma once
// Point-to-nearest-point distances between clouds, on a hash grid (no
// kd-tree dependency). Used to measure codec error when the codec reorders
// points, and Chamfer distances.
#include <vector>

#include "geometry/point_cloud.h"

namespace cairn {

// For every point of `query`, the distance to its nearest point of
// `reference`, searched within `max_distance_m` (farther gets +inf).
std::vector<float> NearestDistances(const PointCloud& query, const PointCloud& reference, float max_distance_m);

struct DistanceStats {
  double mean = 0, max = 0, p95 = 0;
  size_t beyond = 0;  // points with no neighbour within the search radius
};
DistanceStats Summarize(std::vector<float> distances);

}  // namespace cairn
