#pragma once
#include "geometry/point_cloud.h"

namespace cairn {

// One point per occupied voxel: the centroid of its points, mean intensity.
// Output is ordered by voxel key, so the result is deterministic and
// independent of input order. Ring/time columns are dropped (they lose
// meaning once points are merged).
PointCloud VoxelDownsample(const PointCloud& cloud, float voxel_size_m);

}  // namespace cairn

namespace cairn {
// Drops points whose cell_m voxel holds fewer than min_points points:
// isolated returns (rain, snow, dust, multipath) that would otherwise set a
// per-bin maximum. Surfaces keep several points per cell at LiDAR densities.
PointCloud RemoveIsolatedPoints(const PointCloud& cloud, float cell_m, int min_points);
}  // namespace cairn
