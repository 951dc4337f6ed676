#include "geometry/voxel.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>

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
  std::vector<std::pair<uint64_t, uint32_t>> keyed(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) keyed[i] = {key_of(cloud.xyz[i]), static_cast<uint32_t>(i)};
  std::sort(keyed.begin(), keyed.end());
  PointCloud out;
  for (size_t i = 0; i < keyed.size();) {
    size_t j = i;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double isum = 0;
    for (; j < keyed.size() && keyed[j].first == keyed[i].first; ++j) {
      sum += cloud.xyz[keyed[j].second].cast<double>();
      isum += cloud.intensity[keyed[j].second];
    }
    const double n = static_cast<double>(j - i);
    out.push_back((sum / n).cast<float>(), static_cast<float>(isum / n));
    i = j;
  }
  return out;
}

}  // namespace cairn
