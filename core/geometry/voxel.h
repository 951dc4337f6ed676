#pragma once
#include "geometry/point_cloud.h"

namespace cairn {

// One point per occupied voxel: the centroid of its points, mean intensity.
// Output is ordered by voxel key, so the result is deterministic and
// independent of input order. Ring/time columns are dropped (they lose
// meaning once points are merged).
PointCloud VoxelDownsample(const PointCloud& cloud, float voxel_size_m);

}  // namespace cairn
