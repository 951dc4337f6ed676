#include "geometry/voxel.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <unordered_map>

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
  auto key_of = [inv](const Eigen::Vector3f& p) {
    const auto q = [inv](float v) {
      const int64_t k = static_cast<int64_t>(std::floor(v * inv)) + (1 << 20);
      return static_cast<uint64_t>(std::clamp<int64_t>(k, 0, (1 << 21) - 1));
    };
    return (q(p.x()) << 42) | (q(p.y()) << 21) | q(p.z());
  };
  // Accumulate per voxel in a hash map (O(n)), then emit in key order so
  // the output does not depend on hashing or input order.
  struct Acc {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double intensity = 0;
    uint32_t n = 0;
  };
  std::unordered_map<uint64_t, Acc> cells;
  cells.reserve(cloud.size() / 4 + 16);
  for (size_t i = 0; i < cloud.size(); ++i) {
    Acc& a = cells[key_of(cloud.xyz[i])];
    a.sum += cloud.xyz[i].cast<double>();
    a.intensity += cloud.intensity[i];
    ++a.n;
  }
  std::vector<std::pair<uint64_t, const Acc*>> ordered;
  ordered.reserve(cells.size());
  for (const auto& [k, a] : cells) ordered.emplace_back(k, &a);
  std::sort(ordered.begin(), ordered.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  PointCloud out;
  out.reserve(ordered.size());
  for (const auto& [k, a] : ordered)
    out.push_back((a->sum / a->n).cast<float>(), static_cast<float>(a->intensity / a->n));
  return out;
}

}  // namespace cairn

namespace cairn {

PointCloud RemoveIsolatedPoints(const PointCloud& cloud, float cell_m, int min_points) {
  const float inv = 1.0f / cell_m;
  auto key = [inv](const Eigen::Vector3f& p) {
    const auto q = [inv](float v) {
      return static_cast<uint64_t>(static_cast<int64_t>(std::floor(v * inv)) + (1 << 20)) & 0x1FFFFF;
    };
    return (q(p.x()) << 42) | (q(p.y()) << 21) | q(p.z());
  };
  std::unordered_map<uint64_t, int> count;
  count.reserve(cloud.size() / 2 + 16);
  for (const auto& p : cloud.xyz) ++count[key(p)];
  PointCloud out;
  out.reserve(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i)
    if (count[key(cloud.xyz[i])] >= min_points) out.push_back(cloud.xyz[i], cloud.intensity[i]);
  return out;
}

}  // namespace cairn
