#include "geometry/point_cloud.h"

namespace cairn {

Aabb Bounds(const PointCloud& cloud) {
  Aabb box;
  if (cloud.empty()) return box;
  box.min = box.max = cloud.xyz.front();
  for (const auto& p : cloud.xyz) {
    box.min = box.min.cwiseMin(p);
    box.max = box.max.cwiseMax(p);
  }
  return box;
}

}  // namespace cairn
