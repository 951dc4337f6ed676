#include "map/types.h"

#include <cmath>
#include <limits>

namespace cairn {

const char* ToString(SessionState s) {
  switch (s) {
    case SessionState::kOpen: return "open";
    case SessionState::kCommitted: return "committed";
  }
  return "unknown";
}

Aabb MapBounds(const Aabb& local, const Pose& origin) {
  Aabb out;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d c((i & 1) ? local.max.x() : local.min.x(), (i & 2) ? local.max.y() : local.min.y(),
                            (i & 4) ? local.max.z() : local.min.z());
    const Eigen::Vector3f m = (origin * c).cast<float>();
    if (i == 0) {
      out.min = out.max = m;
    } else {
      out.min = out.min.cwiseMin(m);
      out.max = out.max.cwiseMax(m);
    }
  }
  return out;
}

Aabb MapBounds(const PointCloud& local, const Pose& origin) {
  if (local.size() == 0) return MapBounds(Aabb{}, origin);
  Eigen::Vector3d lo = origin * local.xyz[0].cast<double>(), hi = lo;
  for (const auto& p : local.xyz) {
    const Eigen::Vector3d m = origin * p.cast<double>();
    lo = lo.cwiseMin(m);
    hi = hi.cwiseMax(m);
  }
  // Rounded outwards: at map coordinates a float step is up to metres.
  Aabb out;
  for (int a = 0; a < 3; ++a) {
    out.min[a] = static_cast<float>(lo[a]);
    if (out.min[a] > lo[a]) out.min[a] = std::nextafter(out.min[a], -std::numeric_limits<float>::infinity());
    out.max[a] = static_cast<float>(hi[a]);
    if (out.max[a] < hi[a]) out.max[a] = std::nextafter(out.max[a], std::numeric_limits<float>::infinity());
  }
  return out;
}

}  // namespace cairn
