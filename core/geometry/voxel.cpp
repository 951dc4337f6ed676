#include "geometry/voxel.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "common/cell_order.h"

namespace cairn {

PointCloud VoxelDownsample(const PointCloud& cloud, float voxel_size_m) {
  if (voxel_size_m <= 0.f || cloud.empty()) {
    PointCloud copy;
    copy.xyz = cloud.xyz;
    copy.intensity = cloud.intensity;
    return copy;
  }
  const float inv = 1.0f / voxel_size_m;
  // 21 bits per axis covers +-1e6 voxels: +-200 km at 0.2 m.
  const PackedCellKeys keys = PackCellKeys(cloud.size(), [&](size_t i, int a) {
    const int64_t k = static_cast<int64_t>(std::floor(cloud.xyz[i][a] * inv)) + (1 << 20);
    return static_cast<uint32_t>(std::clamp<int64_t>(k, 0, (1 << 21) - 1));
  });
  // Points of a voxel summed in input order, voxels emitted in key order:
  // the result does not depend on input order.
  PointCloud out;
  ForEachCell(keys, StableCellOrder(keys), [&](const uint32_t* first, const uint32_t* last) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double intensity = 0;
    for (const uint32_t* i = first; i != last; ++i) sum += cloud.xyz[*i].cast<double>(), intensity += cloud.intensity[*i];
    const double n = static_cast<double>(last - first);
    out.push_back((sum / n).cast<float>(), static_cast<float>(intensity / n));
  });
  return out;
}

PointCloud RemoveIsolatedPoints(const PointCloud& cloud, float cell_m, int min_points) {
  const float inv = 1.0f / cell_m;
  const PackedCellKeys keys = PackCellKeys(cloud.size(), [&](size_t i, int a) {
    return static_cast<uint32_t>((static_cast<int64_t>(std::floor(cloud.xyz[i][a] * inv)) + (1 << 20)) & 0x1FFFFF);
  });
  std::vector<char> keep(cloud.size(), 0);
  ForEachCell(keys, StableCellOrder(keys), [&](const uint32_t* first, const uint32_t* last) {
    if (last - first >= min_points)
      for (const uint32_t* i = first; i != last; ++i) keep[*i] = 1;
  });
  PointCloud out;
  out.reserve(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i)
    if (keep[i]) out.push_back(cloud.xyz[i], cloud.intensity[i]);
  return out;
}

}  // namespace cairn
