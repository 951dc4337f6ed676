#include "geometry/cloud_distance.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace cairn {
namespace {

struct CellHash {
  size_t operator()(const Eigen::Vector3i& c) const {
    return (static_cast<size_t>(c.x()) * 73856093u) ^ (static_cast<size_t>(c.y()) * 19349663u) ^
           (static_cast<size_t>(c.z()) * 83492791u);
  }
};
struct CellEq {
  bool operator()(const Eigen::Vector3i& a, const Eigen::Vector3i& b) const { return a == b; }
};

}  // namespace

std::vector<float> NearestDistances(const PointCloud& query, const PointCloud& reference, float max_distance_m) {
  const float cell = std::max(max_distance_m, 1e-6f);
  auto cell_of = [cell](const Eigen::Vector3f& p) {
    return Eigen::Vector3i(static_cast<int>(std::floor(p.x() / cell)), static_cast<int>(std::floor(p.y() / cell)),
                           static_cast<int>(std::floor(p.z() / cell)));
  };
  std::unordered_map<Eigen::Vector3i, std::vector<uint32_t>, CellHash, CellEq> grid;
  grid.reserve(reference.size());
  for (size_t i = 0; i < reference.size(); ++i) grid[cell_of(reference.xyz[i])].push_back(static_cast<uint32_t>(i));
  std::vector<float> out(query.size(), std::numeric_limits<float>::infinity());
  for (size_t i = 0; i < query.size(); ++i) {
    const Eigen::Vector3f& q = query.xyz[i];
    const Eigen::Vector3i c = cell_of(q);
    float best = max_distance_m * max_distance_m;
    bool found = false;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find(c + Eigen::Vector3i(dx, dy, dz));
          if (it == grid.end()) continue;
          for (uint32_t j : it->second) {
            const float d2 = (reference.xyz[j] - q).squaredNorm();
            if (d2 <= best) best = d2, found = true;
          }
        }
    if (found) out[i] = std::sqrt(best);
  }
  return out;
}

DistanceStats Summarize(std::vector<float> d) {
  DistanceStats s;
  if (d.empty()) return s;
  double sum = 0;
  size_t finite = 0;
  for (float v : d) {
    if (!std::isfinite(v)) {
      ++s.beyond;
      continue;
    }
    sum += v;
    ++finite;
    s.max = std::max<double>(s.max, v);
  }
  s.mean = finite ? sum / finite : 0;
  const size_t k = std::min(d.size() - 1, static_cast<size_t>(std::ceil(0.95 * d.size())) - 1);
  std::nth_element(d.begin(), d.begin() + k, d.end());
  s.p95 = d[k];
  return s;
}

}  // namespace cairn
