#include "map/types.h"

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

}  // namespace cairn
