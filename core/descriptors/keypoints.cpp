#include "descriptors/keypoints.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "geometry/voxel.h"

namespace cairn {
namespace {

struct CellKey {
  int x, y;
  bool operator==(const CellKey& o) const { return x == o.x && y == o.y; }
};
struct CellHash {
  size_t operator()(const CellKey& c) const {
    return static_cast<size_t>(c.x) * 73856093u ^ static_cast<size_t>(c.y) * 19349663u;
  }
};

// A point is ground when within ground_clearance_m of its cell's lowest point.
PointCloud NonGround(const std::vector<Eigen::Vector3f>& cloud, const FpfhConfig& c) {
  std::unordered_map<CellKey, float, CellHash> lowest;
  auto key = [&](const Eigen::Vector3f& p) {
    return CellKey{static_cast<int>(std::floor(p.x() / c.ground_cell_m)),
                   static_cast<int>(std::floor(p.y() / c.ground_cell_m))};
  };
  for (const auto& p : cloud) {
    auto [it, fresh] = lowest.try_emplace(key(p), p.z());
    if (!fresh) it->second = std::min(it->second, p.z());
  }
  PointCloud out;
  for (const auto& p : cloud)
    if (p.z() > lowest[key(p)] + c.ground_clearance_m) out.push_back(p, 0.f);
  return out;
}

// Deterministic farthest-point sampling starting from the point nearest the origin.
std::vector<size_t> FarthestPoints(const std::vector<Eigen::Vector3f>& pts, size_t k) {
  std::vector<size_t> chosen;
  if (pts.empty()) return chosen;
  std::vector<float> d(pts.size(), std::numeric_limits<float>::max());
  size_t next = 0;
  for (size_t i = 1; i < pts.size(); ++i)
    if (pts[i].squaredNorm() < pts[next].squaredNorm()) next = i;
  while (chosen.size() < std::min(k, pts.size())) {
    const size_t cur = next;
    chosen.push_back(cur);
    float best = -1;
    for (size_t i = 0; i < pts.size(); ++i) {
      d[i] = std::min(d[i], (pts[i] - pts[cur]).squaredNorm());
      if (d[i] > best) best = d[i], next = i;
    }
  }
  return chosen;
}

}  // namespace

std::vector<Eigen::Vector3f> SelectKeypoints(const std::vector<Eigen::Vector3f>& surface, const FpfhConfig& c) {
  const PointCloud candidates = VoxelDownsample(NonGround(surface, c), c.keypoint_voxel_m);
  std::vector<Eigen::Vector3f> out;
  for (size_t i : FarthestPoints(candidates.xyz, static_cast<size_t>(std::max(0, c.max_keypoints))))
    out.push_back(candidates.xyz[i]);
  return out;
}

}  // namespace cairn
